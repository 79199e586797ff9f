# @package end_to_end.framework
# Oracle, the limit of the knob space: every route's true difficulty level and the
# exhaustive-search dictionary (checked: the tuning sweep evaluated the whole space), with
# EneAD's policy.
name: oracle
label: "Oracle: true levels + exhaustive-search dictionary + EneAD policy"
policy: enead
exhaustive: true
perception:
  assignment: level
shield: []   # safety-shield checks to drive under (beyond the paper): [lane_change], [longitudinal, lane_change]
