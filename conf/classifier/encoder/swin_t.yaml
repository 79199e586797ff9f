# The paper's encoder: Swin-T (embed_dim 96, depths 2-2-6-2, heads 3-6-12-24, window 7).
name: swin_t
timm_name: swin_tiny_patch4_window7_224
kwargs: {}
tiny_kwargs: {embed_dim: 24, depths: [1, 1, 1, 1], num_heads: [1, 1, 1, 1]}   # +smoke=ci
pretrained: false          # these machines cannot reach the hub; see pretrained_file
pretrained_file: null      # a local timm checkpoint (pretrained_cfg_overlay file=...)
stage_pooling: mean_std     # the head also sees every earlier stage's mean and std; none = the paper's
