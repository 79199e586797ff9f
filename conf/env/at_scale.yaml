# The paper's driving environment with 500 routes instead of 55 (4:1: 400 train, 100 test):
# enough test routes that a collided share of a few per cent has an interval (#22). The same
# route draw: a route's scene is a function of its index, so routes 0-54 are the paper env's
# (their train/test split, stratified over the larger set, differs).
#   python -m enead.train +experiment=decision env@decision.env=at_scale
defaults:
  - paper
  - _self_
routes: {count: 500, duration_s: 40.0}
