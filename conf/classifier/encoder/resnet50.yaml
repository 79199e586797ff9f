# Baseline: ResNet-50 (residual convolutions).
name: resnet50
timm_name: resnet50
kwargs: {}
tiny_kwargs: {layers: [1, 1, 1, 1]}   # +smoke=ci
pretrained: false
pretrained_file: null
stage_pooling: mean_std     # the head also sees every earlier stage's mean and std; none = the paper's
