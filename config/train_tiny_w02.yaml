# Fine-tune of the tiny model (config/train_tiny.yaml) with w = 0.2: keeps pixels whose chance of
# holding a LiDAR point exceeds 1/6 instead of 1/3, for completeness (UCD).
# Data: make the simulated sets first (commands in models/README.md).
extends: train_tiny.yaml
loss:
  w: 0.2
train:
  out_dir: runs/tiny_w02
  iterations: 6000
  init_from: checkpoints/radar_diffusion_tiny_last.pt
