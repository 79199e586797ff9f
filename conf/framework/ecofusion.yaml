# @package end_to_end.framework
# EcoFusion (the paper's baseline): gated camera / LiDAR / fusion branches per scene type
# (conf/perception/models/ecofusion.yaml has the gate and where it comes from).
name: ecofusion
label: "EcoFusion: gated branches per scene type + RP-DQN"
policy: rpdqn
perception:
  assignment: draw
  configurations: [{model: ecofusion, skip: 0, interpolation: linear}]
shield: []   # safety-shield checks to drive under (beyond the paper): [lane_change], [longitudinal, lane_change]
