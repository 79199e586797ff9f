# Emulator of bevfusion_e: DERIVED, fitted to the published figures in models/bevfusion_e.yaml
# by `python -m enead.perception.fit --models bevfusion_e --scenarios 32` on 2026-12-18 (12800 frames, 205 s).
# Emulated on the val mix (other random streams than the fit): nds 0.7503, map 0.7410, mate 0.2526, mase 0.2422, maoe 0.3374, mave 0.2345, maae 0.1356
# Do not edit by hand: refit instead. Schema: enead.perception.emulator.EmulatorParams.
detection:
  base_logit: 2.8936870536265724
  distance_logit: -1.5
  occlusion_logit: -4.0
  class_logit:
    car: 0.0
    truck: -0.3
    bus: 0.0
  correlation_s: 0.4
errors:
  translation_m: 0.1601314292233095
  translation_per_m: 0.004803942876699285
  lateral_ratio: 0.5
  size_log_std: 0.12407273771911954
  yaw_std_rad: 0.24739256041181343
  yaw_flip_prob: 0.04947851208236268
  velocity_std_mps: 0.18615456376419995
  attribute_error_prob: 0.13498588075760032
  correlation_s: 1.0
scores:
  tp_offset: 0.0
  tp_quality: 0.6
  fp_offset: -1.5
  noise_std: 0.8
false_positives:
  rate_per_frame: 0.5
  lifetime_s: 0.3
conditions:
  rain:
    detection_logit:
    - 0.0
    - 0.0
    - 0.0
    error_scale:
    - 1.0
    - 1.0
    - 1.0
    false_positive_scale:
    - 1.0
    - 1.0
    - 1.0
  fog:
    detection_logit:
    - -0.6922976353679146
    - -1.2242723169761476
    - -3.2862161891685386
    error_scale:
    - 1.0553838108294331
    - 1.0979417853580917
    - 1.2628972951334831
    false_positive_scale:
    - 1.0
    - 1.0
    - 1.0
  snow:
    detection_logit:
    - -1.3823064680987835
    - -1.5470080867877891
    - -1.8002358956394056
    error_scale:
    - 1.1105845174479028
    - 1.123760646943023
    - 1.1440188716511526
    false_positive_scale:
    - 1.0
    - 1.0
    - 1.0
  night:
    detection_logit:
    - -0.20654111257834182
    - -0.30417946353547737
    - -0.3629853936999752
    error_scale:
    - 1.0165232890062674
    - 1.0243343570828383
    - 1.029038831495998
    false_positive_scale:
    - 1.0
    - 1.0
    - 1.0
