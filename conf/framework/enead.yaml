# @package end_to_end.framework
# EneAD: the classifier in the loop predicts the difficulty level; the level and the accuracy
# requirement pick the configuration from the tuning dictionary; EneAD's policy drives.
name: enead
label: "EneAD: adaptive perception (classifier in the loop) + EneAD policy"
policy: enead
perception:
  assignment: predicted
shield: []   # safety-shield checks to drive under (beyond the paper): [lane_change], [longitudinal, lane_change]
