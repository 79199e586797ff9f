# @package end_to_end.framework
# Auto (the paper's baseline): BEVFusion at the full 20 Hz, driven by RP-DQN (RBP-DQN).
name: auto
label: "Auto: BEVFusion at full rate + RP-DQN"
policy: rpdqn
perception:
  assignment: draw
  configurations: [{model: bevfusion, skip: 0, interpolation: linear}]
shield: []   # safety-shield checks to drive under (beyond the paper): [lane_change], [longitudinal, lane_change]
