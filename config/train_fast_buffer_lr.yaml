# Arm S2: arm S (config/train_fast_buffer.yaml) with room for the new channels to matter.
# Why: after arm S's 2,000 iterations at 3e-5 the stem's weights on the hits and recency
# channels average |w| 0.005, against 0.03-0.13 on the others (Lion moves every weight by at
# most lr per step, and they start at zero), so arm S barely used them. Here the peak lr is
# 1e-4, the one the attribute arms that added channels trained at, for 3,000 iterations
# (cosine, 200 warm-up); everything else is arm S's.
# Rule, written before the run: arm S's (the pooled 2 % over stage 5 at each model's own best
# 5-frame threshold, the guards within 2 %, VoD CD no worse, then check4_low once, then the
# node benchmark). A higher lr alone could move stage 5 too: if S2 passes, the same recipe
# without the two channels (--set 'model.input_channels=[range,mount,history]'
# --set train.out_dir=runs/buffer_s2_control) says how much of it is the channels.
#   radar-diffusion train --config config/train_fast_buffer_lr.yaml [--resume]
extends: train_fast_buffer.yaml
train:
  lr: 1.0e-4
  iterations: 3000
  out_dir: runs/buffer_s2
