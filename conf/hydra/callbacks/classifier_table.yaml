# @package hydra.callbacks
# The paper's classifier table (Ene-Q, accuracy per encoder), written when a multirun ends:
# <sweep dir>/classifier_encoders.md and .csv. The paper's own figures sit beside ours.
classifier_table:
  _target_: enead.report.table.MetricsTable
  name: classifier_encoders
  title: "Scenario difficulty classifier: Ene-Q and accuracy per encoder"
  note: >-
    Measured figures are emulated (images rendered from SUMO scenes, levels from the SparseBEV
    emulator's NDS). Ene-Q at the configured classification rate and device; "paper" columns:
    the paper's table "Evaluation of Energy Consumption and Accuracy of Scenario Difficulty
    Classification Model".
  key: encoder
  columns:
    - {header: Encoder, key: encoder}
    - {header: "Ene-Q (kWh/100 km)", key: ene_q_kwh_per_100km, format: ".5f"}
    - {header: "Accuracy (%)", key: test.accuracy, scale: 100.0, format: ".1f"}
    - {header: "Accuracy, argmax (%)", key: test.accuracy_argmax, scale: 100.0, format: ".1f"}
    - {header: "GFLOPs/image", key: flops_per_image, scale: 1.0e-9, format: ".3f"}
    - {header: "Ene-Q at 224 x 224 (kWh/100 km)", key: ene_q_kwh_per_100km_224, format: ".5f"}
    - {header: "CPU latency (ms)", key: cpu_latency_ms.median, format: ".1f"}
  reference_columns:
    - {header: "paper Ene-Q (kWh/100 km)", key: ene_q_kwh_per_100km, format: ".3f"}
    - {header: "paper accuracy (%)", key: accuracy_pct, format: ".1f"}
  reference:
    vit: {ene_q_kwh_per_100km: 0.132, accuracy_pct: 95.2}
    mobilenet: {ene_q_kwh_per_100km: 0.008, accuracy_pct: 86.7}
    resnet50: {ene_q_kwh_per_100km: 0.054, accuracy_pct: 91.3}
    swin_t: {ene_q_kwh_per_100km: 0.058, accuracy_pct: 94.9}
