# Stage 5 arm G: the control arm (config/train_fast_cont.yaml, stage 4's recipe continued from
# the shipped weights) with the learning rate warmed up over 200 iterations and decayed to 0 on
# a cosine: does the schedule alone keep Astyx where the constant 5e-5 lost 5.7 % CD? Read
# beside arm F (config/train_fast_delft_cos.yaml), under the same rule.
#   radar-diffusion train --config config/train_fast_cont_cos.yaml [--resume]
extends: train_fast_cont.yaml
train:
  out_dir: runs/fast_cont_cos
  lr_schedule: cosine
  warmup: 200
