# Baseline: MobileNetV2 (depth-wise separable convolutions), width 1.0.
name: mobilenet
timm_name: mobilenetv2_100
kwargs: {}
tiny_kwargs: {}   # already small enough for +smoke=ci
pretrained: false
pretrained_file: null
stage_pooling: mean_std     # the head also sees every earlier stage's mean and std; none = the paper's
