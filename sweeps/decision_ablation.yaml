# An ablation of EneAD's agent (#22): the paper's form (gamma 0.9, a horizon of about 1 s at
# a 0.1 s decision period) against a variant, each trained with the same seeds and driven on
# the same 100 test routes (conf/env/at_scale.yaml), then <sweep dir>/ablation.md and .json:
# the variant against the paper's form, paired by seed and route, with 95 % intervals
# (enead.report.ablation; conf/hydra/callbacks/ablation.yaml).
#   python -m enead.sweep decision_ablation [+smoke=ci] [more overrides]
# Another variant: override the varying key and the baseline, for example
#   python -m enead.sweep decision_ablation decision.agent.gamma=0.9,0.95 \
#     hydra.callbacks.ablation.baseline=decision.agent.gamma=0.9
experiment: decision
overrides:
  - seed=0,1
  - decision.agent.gamma=0.9,0.99
  - env@decision.env=at_scale
  - hydra/callbacks=ablation
  - "hydra.callbacks.ablation.baseline='decision.agent.gamma=0.9'"
  - hydra/launcher=local        # joblib, 2 workers (conf/hydra/launcher/local.yaml)
  - decision.training.collector_process=false
  - decision.eval_workers=1
  - decision.eval_shielded=false   # the unshielded agent is what the ablation judges
