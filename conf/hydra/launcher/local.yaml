# EneAD's local launcher for multirun stages: joblib with two worker processes (the machines
# have 2 cores; libsumo needs one process per simulation, which joblib's loky workers give).
# The recipes in sweeps/ select it; on a cluster pass another launcher last, for example
# hydra/launcher=submitit_slurm or hydra/launcher=ray (docs/end_to_end.md).
defaults:
  - joblib
  - _self_

n_jobs: 2
