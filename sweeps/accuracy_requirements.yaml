# The paper's accuracy-requirement study: EneAD end to end at A1..A8 (the dictionary's answer
# for each requirement), one job per requirement in <sweep dir>/A1/ ... <sweep dir>/A8/.
# Inputs as for sweeps/end_to_end.yaml.
#   python -m enead.sweep accuracy_requirements [inputs] [more overrides]
experiment: end_to_end
overrides:
  - framework=enead
  - accuracy.default=A1,A2,A3,A4,A5,A6,A7,A8
  - hydra/launcher=local        # joblib, 2 workers (conf/hydra/launcher/local.yaml)
  - hydra.sweep.subdir=${accuracy.default}
