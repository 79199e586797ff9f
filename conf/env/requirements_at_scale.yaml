# The accuracy requirements at scale (`python -m enead.reproduce --full`'s requirements_at_scale
# stage, issue #20: at least 50 test routes per requirement A1..A8): 50 test routes of 2
# minutes (4:1 of 250 routes), drawn as test_at_scale's, so none is a scene of the scenario
# dataset or of the decision's training routes.
defaults:
  - test_at_scale
  - _self_
routes: {count: 250}
