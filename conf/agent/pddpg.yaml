# @package decision.agent
# P-DDPG (Hausknecht and Stone 2016): the parameterized action collapsed into one continuous
# action (3 scores and 6 parameters), trained with DDPG.
name: pddpg
target_penalty: 0.0
actor_regulariser: 0.0
