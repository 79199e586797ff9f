# @package _global_
# Robust decision: train an agent on the train routes with perturbed perception, evaluate
# it on the test routes:
#   python -m enead.train +experiment=decision agent=enead|pdqn|rpdqn|pddpg|rule
defaults:
  - /agent: enead
  - /env@decision.env: paper

task_name: decision_${decision.agent.name}
task: enead.decision.experiment
sweep_metrics: [test.overall.ttc_r, test.overall.vel, test.overall.ac, test.overall.dec]

decision:
  training:
    total_frames: 150000
    frames_per_batch: 100
    updates_per_frame: 0.5
    warmup_frames: 10000
    learn_start: 1000
    collector_process: true   # the env steps in its own process beside the learner
    shield: []   # the paper's: trains unshielded; [lane_change] trains under the shield's gap check
  eval_workers: 2
  eval_ground_truth: true   # drive the test routes once more on ground truth (what perception costs)
  eval_shielded: true   # and once under the safety shield (beyond the paper; not in its table)
  shield:   # the safety shield's checks (enead.decision.agents.shield; its thresholds: +decision.shield.KEY)
    longitudinal: true
    lane_change: true
