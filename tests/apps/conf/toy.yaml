defaults:
  - override hydra/sweeper: enead_bo
  - _self_

model: small
skip: 0
level: 1
fail_skip: -1
nan_skip: -1
report_sem: false

hydra:
  sweeper:
    params:
      model: choice(small, medium, large)
      skip: range(0, 6)
    objectives: {flops: minimize, nds: maximize}
    instances: [[level=1], [level=2]]
    requirements: {nds: [0.60, 0.65, 0.70, 0.74]}
    anchors: [[model=small, skip=5], [model=large, skip=0]]
    max_evals: 8
    seed: 0
