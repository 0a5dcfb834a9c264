# Stage 5 candidate: the shipped default (stage 4) fine-tuned with CD's prediction-to-LiDAR
# half as a loss term (loss.occupancy_precision_weight: the occupancy-weighted mean distance
# to the nearest LiDAR pixel), so a far ghost blob costs more than a near one; the data,
# teacher and schedule of stage 4. Stage 4's checkpoint first:
#   mkdir -p runs/stage4 && git show 9a4a7e5:checkpoints/radar_diffusion_astyx_fast_last.pt \
#       > runs/stage4/last.pt
#   radar-diffusion train --config config/train_fast_prec.yaml [--resume]
# The arms of docs/tuning/precision_flip_steps_2026-12-18.md (section 1):
# --set loss.occupancy_precision_weight=W --set train.out_dir=runs/prec_W (W 0: the control, stage 4 trained on as it was).
extends: train_fast_attr.yaml
model:
  input_channels: [range, mount, history]
loss:
  occupancy_precision_weight: 0.1
  occupancy_precision_cap: 2.0
train:
  out_dir: runs/prec
  init_from: runs/stage4/last.pt
  seed: 6
  attribute_dropout: 0.0  # no rcs or doppler input: nothing to blank
