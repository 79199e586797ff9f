# @package _global_
# +smoke=ci: any experiment at CI size, a run of at most 2 minutes on 2 cores.
# ci_sizes.<experiment key> is merged over that experiment's settings at start-up (a key set on
# the command line keeps the user's value, validated as any other); every
# experiment must have an entry here (a missing one is a config error, so CI covers it).
smoke: true
levels:                 # 2 levels, as the CI tuning; 2 draws per scenario
  count: 2
  draws: 2
  workers: 1            # two small draws: a process pool costs more than it saves
ci_sizes:
  energy_budget:        # a 40 s cycle instead of 700 s
    cycle:
      synthetic:
        segments:
          - {duration_s: 20, speed_mps: 20.0}
          - {duration_s: 20, speed_mps: 0.0}
  scenarios:            # 6 clips of 4 s
    count: 6
    duration_s: 4.0
  calibrate:            # 3 clips, 2 models
    scenarios: 3
    generalization_scenarios: 0
    models: [sparsebev, bevfusion]
  predictor:            # 6 clips, a few thousand samples, 1 epoch
    dataset: {count: 6, duration_s: 10.0}
    train_samples: 4000
    eval_samples: 1000
    epochs: 1
  classifier:           # 8 clips of 4 s, 4 images each, tiny encoder, 1 epoch
    data:
      scenarios: {count: 8, duration_s: 4.0}
      images_per_scenario: 4
      tile_hw: [32, 32]
    epochs: 1
    batch_size: 16
    latency_runs: 3
  tune:                 # 8 clips of 4 s, 2 levels (the sweeper's own CI sizes: hydra.sweeper.ci)
    dataset: {count: 8, duration_s: 4.0}
  decision:             # 10 routes of 8 s, 600 steps of training, 2 test routes
    env:
      routes: {count: 10, duration_s: 8.0}
      perception:         # the CI's 2 levels: cut from 8 short clips, two configurations
        dataset: {count: 8, duration_s: 4.0}
        by_level:
          - {model: bevfusion_e, skip: 9, interpolation: linear}
          - {model: bevfusion_e, skip: 0, interpolation: linear}
    training:
      total_frames: 600
      frames_per_batch: 50
      warmup_frames: 200
      learn_start: 200
      updates_per_frame: 0.5
    eval_workers: 1
  decision_gym:         # 600 steps of ParamTarget, 50 greedy episodes
    training:
      total_frames: 600
      warmup_frames: 100
      learn_start: 100
    eval_every_frames: 300
    eval_episodes: 50
  end_to_end:           # the decision's CI routes, 2 test routes, one drive each
    env:
      routes: {count: 10, duration_s: 8.0, test_duration_s: null}
      perception:
        dataset: {count: 8, duration_s: 4.0}   # the CI classifier's and tuner's dataset
    repeats: 1
