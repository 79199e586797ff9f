# The end-to-end comparison at scale (`python -m enead.reproduce --full`'s end_to_end_at_scale
# stage, issue #20): 300 test routes of 2 minutes (4:1 of 1,500 routes; the training split is
# never driven here). route_seed 1: no test route is a scene of the scenario dataset (the
# classifier's images, the tuner's instances) or of the decision stage's training routes,
# which are route_seed 0's draws; the paper env's test routes are dataset scenes (docs/end_to_end.md).
defaults:
  - paper
  - _self_
routes: {count: 1500, duration_s: 40.0, test_duration_s: 120.0}
route_seed: 1
