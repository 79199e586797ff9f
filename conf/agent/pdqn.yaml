# @package decision.agent
# P-DQN (Xiong et al. 2018): no regulariser.
name: pdqn
target_penalty: 0.0
actor_regulariser: 0.0
