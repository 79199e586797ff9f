# @package _global_
# Knob tuning (paper: "Knob tuning for Finding Promising Configurations", Algorithm 1):
#   python -m enead.train -m +experiment=tune          # 4 levels x the 80-configuration space
# One job evaluates one configuration on one level's training scenarios; the enead_bo sweeper
# (docs/tuning.md) proposes them and writes <sweep dir>/dictionary.yaml. Without -m one run
# evaluates tune.model / tune.skip / tune.interpolation on tune.level.
defaults:
  - override /hydra/sweeper: enead_bo
  - _self_

task_name: tune
task: enead.tuning.experiment
sweep_metrics: [flops_per_s, vehicle_nds, ene_p_kwh_per_100km, vehicle_nds_sem]  # _sem: the sweeper records it

tune:
  dataset:              # the scenario dataset (same as +experiment=scenarios: shared cache)
    count: 160
    duration_s: 20.0
  split: train
  level: 1
  model: bevfusion_e
  skip: 0
  interpolation: linear
  workers: 2
  draws: 1              # emulator draws averaged per evaluation (> 1: vehicle_nds_sem too)
  target_sem: null      # e.g. 0.002: draws = pilot `draws`, then as many as its std asks
  max_draws: 32
  threads: 1            # torch threads for the trajectory predictor

hydra:
  sweeper:
    # The paper's knob space (conf/knobs/paper.yaml; a test keeps the two in step).
    params:
      tune.model: choice(sparsebev, sparsefusion, bevfusion, bevfusion_e)
      tune.skip: range(0, 10)
      tune.interpolation: choice(linear, prediction)
    objectives: {flops_per_s: minimize, vehicle_nds: maximize}
    instances: [[tune.level=1], [tune.level=2], [tune.level=3], [tune.level=4]]
    meta: true
    requirements:
      vehicle_nds: ${oc.dict.values:accuracy.thresholds}
    cost_estimate: enead.tuning.experiment.estimated_flops_per_s
    known_cost: null      # enead.tuning.experiment.exact_flops_per_s: the cost used exactly
    method: bo
    max_evals: 80         # paper: N = 80 (= this space: the dictionary is the exhaustive one)
    batch_size: 1
    seed: ${seed}
    max_failure_rate: 0.25
    # +smoke=ci: these replace the settings above when the app's config has smoke: true
    ci:
      params:
        tune.model: choice(sparsebev, bevfusion_e)
        tune.skip: range(0, 2)
        tune.interpolation: choice(linear)
      instances: [[tune.level=1], [tune.level=2]]
      max_evals: 4          # the whole CI space: its dictionary is the exhaustive one (Oracle)
