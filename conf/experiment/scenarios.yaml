# @package _global_
# The scenario dataset of the traffic world (the paper's 20 fps synthetic data, on SUMO):
#   python -m enead.train +experiment=scenarios [scenarios.count=400] [world.road.lanes=[3]]
# Clips are cached under paths.cache_dir; running again with the same config reuses them.
task_name: scenarios
task: enead.world.experiment
sweep_metrics: [frames]

scenarios:
  count: 640              # 640 clips x 20 s x 20 Hz = 256,000 frames
  duration_s: 20.0        # nuScenes scenes are 20 s long
  bands: [low, medium, high]
  test_fraction: 0.2      # train/test 4:1, by scenario
  workers: 2
  plot: true
