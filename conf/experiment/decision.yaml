# @package _global_
# Robust decision: train an agent on the train routes with perturbed perception, evaluate
# it on the test routes:
#   python -m enead.train +experiment=decision agent=enead|pdqn|rpdqn|pddpg|rule
defaults:
  - /agent: enead

task_name: decision_${decision.agent.name}
task: enead.decision.experiment
sweep_metrics: [test.overall.ttc_r, test.overall.vel, test.overall.ac, test.overall.dec]

decision:
  env:
    backend: sumo
    routes: {count: 55, duration_s: 40.0}   # the paper's 55 routes, 4:1 train/test
    perception:
      mode: emulated
      assignment: level          # each route runs its difficulty level's configuration
      dictionary: null           # a tuning sweep's dictionary.yaml (make reproduce: the tuning stage's)
      requirement: ${accuracy.thresholds.${accuracy.default}}   # A6 = 0.74 by default
      tracking: {coast_s: 1.0}   # object permanence through missed detections; 0 = off
  training:
    total_frames: 150000
    frames_per_batch: 100
    updates_per_frame: 0.5
    warmup_frames: 10000
    learn_start: 1000
  eval_workers: 2
