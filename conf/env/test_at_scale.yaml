# The end-to-end comparison at scale (`python -m enead.reproduce --full`'s end_to_end_at_scale
# stage, issue #20): 300 test routes of 2 minutes (4:1 of 1,500 routes; the training split is
# never driven here). A route's scene is drawn from (route_seed, its index), the scenario
# dataset's from (seed, index) and the decision's training routes from route_seed 0, so with
# this route_seed no test route is a scene of the dataset (the classifier's images, the tuner's
# instances) or of the decision's training, whatever the run's seed (0, 1, 2 ...); the paper
# env's test routes are dataset scenes of a seed-0 run (docs/end_to_end.md).
defaults:
  - paper
  - _self_
routes: {count: 1500, duration_s: 40.0, test_duration_s: 120.0}
route_seed: 1000001
