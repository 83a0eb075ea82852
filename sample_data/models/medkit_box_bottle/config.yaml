model:
  architecture: resnet18_baseline_att
  upsample_channels: 64
  input_size:
  - 456
  - 128
  crop: bottom_half
  pretrained: null
augment:
  enabled: true
  rotation_deg: 15.0
  translation_frac: 0.1
  scale_range:
  - 0.8
  - 1.2
  brightness: 0.2
  contrast: 0.2
targets:
  stdev: 0.1
  mask_unlabelled: true
  peak_weight: 10.0
eval:
  cmap_threshold: 0.1
  refine_window: 5
  pck_px: 5.0
  reference_size:
  - 912
  - 256
  oks_sigma: 0.05
  distance_bins_m:
  - 0.0
  - 1.0
  - 1.5
  - 2.0
  - 2.5
  - 3.0
  - 4.0
  - 6.0
epochs: 10
batch_size: 16
lr: 0.001
lr_steps:
- 6
- 9
lr_gamma: 0.1
weight_decay: 0.0
workers: 1
seed: 0
amp: true
channels_last: false
device: auto
threads: null
checkpoint_every: 5
normalize: imagenet
cache_max_mb: 2048
max_train_images: null
max_val_images: 300
ddp_backend: auto
init: build/models/all/run/checkpoints/best.pt
allow_resize: false
