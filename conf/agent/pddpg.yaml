# @package decision.agent
# P-DDPG (Hausknecht and Stone 2016): the parameterized action collapsed into one continuous
# action (3 scores and 6 parameters), trained with DDPG.
name: pddpg
target_penalty: 0.0
actor_regulariser: 0.0
gamma: 0.9   # the discount (the paper's: at a 0.1 s decision period, about 1 s ahead)
