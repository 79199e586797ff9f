# @package end_to_end.framework
# Distill (the paper's baseline): the DistillBEV student (BEVDepth R50 distilled from MVP).
name: distill
label: "Distill: DistillBEV student at full rate + RP-DQN"
policy: rpdqn
perception:
  assignment: draw
  configurations: [{model: distillbev, skip: 0, interpolation: linear}]
shield: []   # safety-shield checks to drive under (beyond the paper): [lane_change], [longitudinal, lane_change]
