# @package decision.agent
# EneAD's robust decision: P-DQN with the critic-target regulariser
#   y = r + gamma (Q'(s', x'(s')) - beta_1 ||x'(s') - a_{t+1}||^2), beta_1 = 0.4 (the paper).
name: enead
target_penalty: 0.4
actor_regulariser: 0.0
gamma: 0.9   # the discount (the paper's: at a 0.1 s decision period, about 1 s ahead)
