# @package decision.agent
# RP-DQN / RBP-DQN (Xia et al., ICDE 2024; the paper's Auto baseline's agent): P-DQN with a
# regulariser on the actor's update, beta_2 ||x(s) - x_t||^2 (same weight as EneAD's beta_1).
name: rpdqn
target_penalty: 0.0
actor_regulariser: 0.4
gamma: 0.9   # the discount (the paper's: at a 0.1 s decision period, about 1 s ahead)
