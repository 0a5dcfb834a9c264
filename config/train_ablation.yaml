# Table III ablation at a reduced CPU budget: 500 iterations from the shipped run's checkpoint,
# one change at a time, e.g.
#   radar-diffusion train --config config/train_ablation.yaml --set loss.w=2.0 \
#     --set train.out_dir=runs/ablation/w2
#   ... --set loss.objective=original --set train.out_dir=runs/ablation/original
#   ... --set bev.num_frames=1 --set train.out_dir=runs/ablation/frames1
# (`make ablation` runs them all and exports each). The reference row is the same 500
# iterations with nothing changed, so every row has the same budget.
# Data: make the simulated sets first (commands in models/README.md).
extends: train_tiny.yaml
loss:
  w: 0.2
train:
  out_dir: runs/ablation/CHANGE_ME
  iterations: 500
  init_from: checkpoints/radar_diffusion_tiny_last.pt
  ema_decay: 0.99
  val_every: 500
