# The driving environment of the decision and end-to-end experiments (one definition, so both
# drive the same routes). Schema: enead.decision.env.EnvSettings.
backend: sumo
lateral_model: sublane       # kinematic: SUMO without its sublane model, the ego moved by EneAD (docs/world.md)
routes: {count: 55, duration_s: 40.0, test_duration_s: null}   # the paper's 55 routes, 4:1 train/test
route_seed: 0               # 0: the scenario dataset's own draws (routes 0..54 are its scenes)
perception:
  mode: emulated
  assignment: level          # each route runs its difficulty level's configuration
  dictionary: null           # a tuning sweep's dictionary.yaml (make reproduce: the tuning stage's)
  requirement: ${accuracy.thresholds.${accuracy.default}}   # A6 = 0.74 by default
  tracking: {coast_s: 1.0}   # object permanence through missed detections; 0 = off
