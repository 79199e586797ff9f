# @package _global_
# An agent of the decision stage on any parameterized-action gymnasium env (docs/decision.md,
# "The agents on another env"):
#   python -m enead.train +experiment=decision_gym agent=enead|pdqn|rpdqn|pddpg \
#     [decision.env_id=ID] [+decision.env_kwargs.KEY=VALUE]
defaults:
  - /agent: enead

task_name: decision_gym_${decision.agent.name}
task: enead.decision.gym_experiment
sweep_metrics: [test.return_mean]

decision:
  env_id: enead/ParamTarget-v0
  env_kwargs: {}              # gym.make keywords: +decision.env_kwargs.steps=10
  agent:
    warmup: random              # no rule driver outside the driving env
    exploration:
      noise_start: [0.3]        # one std for every parameter
      noise_end: [0.05]
  training:
    total_frames: 15000
    frames_per_batch: 50
    updates_per_frame: 1.0
    warmup_frames: 500
    learn_start: 500
    collector_process: false    # the env steps in this process: runs repeat step for step
    checkpoint_every: 2000
  eval_every_frames: 2500
  eval_episodes: 200
