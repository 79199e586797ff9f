# @package decision.agent
# P-DQN (Xiong et al. 2018): no regulariser.
name: pdqn
target_penalty: 0.0
actor_regulariser: 0.0
gamma: 0.9   # the discount (the paper's: at a 0.1 s decision period, about 1 s ahead)
