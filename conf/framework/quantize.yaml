# @package end_to_end.framework
# Quantize (the paper's baseline): BEVFusion in FP16 (each operation counted 0.5 FP32).
name: quantize
label: "Quantize: BEVFusion FP16 at full rate + RP-DQN"
policy: rpdqn
perception:
  assignment: draw
  configurations: [{model: bevfusion_fp16, skip: 0, interpolation: linear}]
shield: []   # safety-shield checks to drive under (beyond the paper): [lane_change], [longitudinal, lane_change]
