# @package _global_
# The scenario-difficulty classifier (paper: "Development of Our Scenario Classification Model"):
#   python -m enead.train +experiment=classifier [classifier/encoder=vit|mobilenet|resnet50]
# Sizes are chosen so that the default run finishes within 20 minutes on 2 CPU cores
# (docs/performance.md); on GPUs set classifier.accelerator=gpu classifier.devices=N.
defaults:
  - /classifier/encoder: swin_t
  - _self_

task_name: classifier
task: enead.classifier.experiment
sweep_metrics: [test.accuracy, ene_q_kwh_per_100km]

classifier:
  data:
    scenarios:            # the scenario dataset (same as +experiment=scenarios: shared cache)
      count: 640        # the scenarios stage's dataset: its levels.json labels them
      duration_s: 20.0
    images_per_scenario: 8    # 640 scenarios x 8 = 5,120 images: 8 epochs fit the 20 minutes
    tile_hw: [24, 32]     # six 24 x 32 camera tiles -> a 48 x 96 stitched image
    workers: 2
  manifest: null
  head:
    hidden: [256, 128, 64]   # paper
    dropout: 0.5             # paper
    refit_epochs: 8          # head refitted on the frozen encoder; 0 = the paper's (docs/classifier.md)
  mc:
    passes: 10               # paper: T = 10
    threshold: 0.02          # paper: G = 0.02
    threshold_rule: paper    # validation: G calibrated on the validation images (docs/classifier.md)
    moved_share: 0.05        # validation: at most this share of right answers moved by G
  optim:
    lr: 0.0003            # paper: Adam at 0.01; from scratch Swin-T collapses at 1e-3 already
    weight_decay: 0.05
    warmup_epochs: 1.0
    label_smoothing: 0.0
    class_weights: none   # balanced: sklearn's n / (k n_level) weights (docs/classifier.md)
    hflip: 0.5            # mirror training images left-right with this probability
  epochs: 8
  batch_size: 32        # twice the steps of 64 in the same time: from scratch, steps count
  val_share: 0.1
  precision: auto       # bf16-mixed where the hardware computes bf16 natively, else fp32 on CPUs
  accelerator: auto
  devices: 1
  strategy: auto
  threads: 0
  classification_hz: 20.0
  latency_runs: 20
