# The paper's RL table: EneAD against P-DQN, RP-DQN, P-DDPG and the rule driver, each trained
# with several seeds (seed varies slowest, so every agent has seed 0 first), then
# <sweep dir>/decision_agents.md and .csv (conf/hydra/callbacks/decision_table.yaml).
#   python -m enead.sweep decision_agents [+smoke=ci] [more overrides]
experiment: decision
# Two jobs side by side (joblib, 2 workers), each stepping its environment in its own worker
# process instead of a collector process, as in sweeps/decision_policies.yaml.
overrides:
  - seed=0,1,2,3,4               # issue 20: five training seeds per agent
  - agent=enead,pdqn,rpdqn,pddpg,rule
  - hydra/callbacks=decision_table
  - hydra/launcher=local        # joblib, 2 workers (conf/hydra/launcher/local.yaml)
  - decision.training.collector_process=false
  - decision.eval_workers=1
