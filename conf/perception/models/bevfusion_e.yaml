# BEVFusion-e, the ensemble entry of BEVFusion (camera + LiDAR; emulated)
# Published figures with their sources: the targets the emulator is calibrated to
# (python -m enead.perception.fit). Schema: enead.perception.zoo.PerceptionModel.
name: bevfusion_e
label: "BEVFusion-e, the ensemble entry of BEVFusion (camera + LiDAR; emulated)"
modality: fusion
cost:
  gflops_per_run: 1012.8
  precision: fp32
  source: "bevfusion README and issues #23, #306: 'e means ensemble' of models with different FPNs; FLOPs not published"
  derivation: "An ensemble runs every member: at least 2 BEVFusion-size members, 2 x 506.4 = 1012.8 GFLOPs (derived; a lower bound)."
published:
  # the validation equivalent of the published test figures (every emulator is calibrated
  # on one split, validation; the owner's decision): see derivation
  nds: 0.7459
  map: 0.7328
  mate: 0.2537
  mase: 0.2431
  maoe: 0.3382
  mave: 0.2325
  maae: 0.1374
  split: val
  source: "bevfusion README: test NDS 0.7609, mAP 0.7499 (no val figure); TP errors: the Papers-with-Code listing (test, rounded: mATE 0.24, mASE 0.23, mAOE 0.32, mAVE 0.22, mAAE 0.13)"
  derivation: "Validation equivalent from the closest published pair, BEVFusion (MIT) C+L, the ensemble's member: its test scores exceed its val scores by 0.0150 NDS (0.7288 vs 0.7138) and 0.0171 mAP (0.7023 vs 0.6852), so NDS 0.7609 - 0.0150 = 0.7459 and mAP 0.7499 - 0.0171 = 0.7328. BEVFusion's test TP errors are not published, so they cannot be shifted one by one: the ensemble's five test TP errors are scaled by the one factor (1.057) that makes the NDS formula give 0.7459 with that mAP (sum of errors 1.14 -> 1.205)."
robustness:   # NDS under the condition / clean NDS, at severity 1, 2, 3
  ratios:
    rain: [1.0, 1.0, 1.0]
    fog: [0.9176, 0.8372, 0.5017]
    snow: [0.8094, 0.78, 0.7325]
    night: [0.9784, 0.9672, 0.9604]
  source: "No robustness figures for the ensemble: BEVFusion's MultiCorrupt ratios (the stand-in)."
