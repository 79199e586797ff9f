# Baseline: ViT-B/16 (global attention over image patches).
name: vit
timm_name: vit_base_patch16_224
kwargs: {}
tiny_kwargs: {embed_dim: 48, depth: 1, num_heads: 1}   # +smoke=ci
pretrained: false
pretrained_file: null
stage_pooling: mean_std     # the head also sees every earlier stage's mean and std; none = the paper's
