# The fast model with the radar points' RCS and Doppler as inputs (issue 23's ablation):
# stage 3 (config/train_fast_distill.yaml, its runs/fast_distill/last.pt) with two more input
# channels, ``rcs`` (RCS rank per pixel) and ``doppler`` (speed over the ground per pixel,
# core.attributes), whose weights start at zero, so the run starts as the shipped model; each
# is blanked in 20 % of the samples so a driver without the fields still gets a good model.
# The ablation's other arm is the same run without them (models/README.md):
#   radar-diffusion train --config config/train_fast_attr.yaml [--resume]
#   radar-diffusion train --config config/train_fast_attr.yaml \
#       --set model.input_channels=[range,mount,history] --set train.out_dir=runs/abl_noattr
extends: train_fast_distill.yaml
model:
  input_channels: [range, mount, history, rcs, doppler]
train:
  out_dir: runs/abl_attr
  init_from: runs/fast_distill/last.pt
  iterations: 2000
  seed: 5
  attribute_dropout: 0.2
