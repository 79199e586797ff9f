# The agents on ParamTarget (enead/ParamTarget-v0, docs/decision.md "The agents on another
# env"): EneAD's agent against P-DQN, 5 training seeds each, on the 10-decision version in
# which a wrong choice ends the episode (as a collision ends a drive: with the critic-target
# penalty masked where the episode ends, ending early could pay). When the sweep ends,
# <sweep dir>/ablation.md and .json: each agent's mean greedy return and its difference to
# P-DQN's, paired by training seed and evaluation episode, with 95 % intervals.
#   python -m enead.sweep gym_agents [+smoke=ci] [more overrides]
# The one-step task: +decision.env_kwargs.steps=1 +decision.env_kwargs.wrong_ends=false
experiment: decision_gym
overrides:
  - agent=pdqn,enead
  - seed=0,1,2,3,4
  - +decision.env_kwargs.steps=10
  - +decision.env_kwargs.wrong_ends=true
  - hydra/callbacks=ablation
  - "hydra.callbacks.ablation.baseline='agent=pdqn'"
  - hydra/launcher=local        # joblib, 2 workers (conf/hydra/launcher/local.yaml)
