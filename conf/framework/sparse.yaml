# @package end_to_end.framework
# Sparse (the paper's baseline): SparseBEV, a sparse camera-only detector, in Auto's pipeline.
name: sparse
label: "Sparse: SparseBEV at full rate + RP-DQN"
policy: rpdqn
perception:
  assignment: draw
  configurations: [{model: sparsebev, skip: 0, interpolation: linear}]
shield: []   # safety-shield checks to drive under (beyond the paper): [lane_change], [longitudinal, lane_change]
