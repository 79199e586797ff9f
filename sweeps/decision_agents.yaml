# The paper's RL table: EneAD against P-DQN, RP-DQN, P-DDPG and the rule driver, each trained
# with several seeds (seed varies slowest, so every agent has seed 0 first), then
# <sweep dir>/decision_agents.md and .csv (conf/hydra/callbacks/decision_table.yaml).
#   python -m enead.sweep decision_agents [+smoke=ci] [more overrides]
experiment: decision
overrides:
  - seed=0,1,2
  - agent=enead,pdqn,rpdqn,pddpg,rule
  - hydra/callbacks=decision_table
