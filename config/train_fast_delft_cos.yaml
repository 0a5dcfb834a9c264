# Stage 5 arm F: candidate D's streets (config/train_fast_delft.yaml: the View-of-Delft-like
# canyons of data/sim_vod/train swapped for data/sim_delft/train_low, seed 4401, which moved
# the three VoD frames' CD furthest, 0.511 -> 0.461) without D's high-mount anchor, the Astyx
# pairs taught by radar_diffusion_astyx_sharp.ts as in stage 4, and with the learning rate
# warmed up over 200 iterations and decayed to 0 on a cosine (train.lr_schedule). Every
# continuation at a constant 5e-5, the unchanged recipe included, drifted Astyx by 5-10 % CD;
# the hypothesis: Lion's full-size sign steps from fresh moments do that, small final steps
# keep it. Arm G (config/train_fast_cont_cos.yaml) is the same schedule on stage 4's data.
# Rule, written before the run: judged at stage 4's operating point, first on
# benchmarks/candidate_eval.sh, then every row of benchmarks/card_eval.sh. Ship only if every
# issue 23 bar the default meets is still met, every row is within 2 % of the default on CD
# and UCD, and the VoD CD is better.
#   radar-diffusion train --config config/train_fast_delft_cos.yaml [--resume]
extends: train_fast_cont.yaml
train:
  data:
  - data/astyx/dataset_astyx_hires2019#0:300
  - data/astyx/dataset_astyx_hires2019#0:300
  - data/astyx/dataset_astyx_hires2019#0:300
  - data/astyx/dataset_astyx_hires2019#0:300
  - data/astyx/dataset_astyx_hires2019#0:300
  - data/astyx/dataset_astyx_hires2019#0:300
  - data/sim_delft/train_low
  - data/sim5/train_low
  - data/sim5/train_high
  - data/sim_delft/train_low@1
  - data/sim5/train_high@1
  - data/sim5/train_low@3
  out_dir: runs/fast_delft_cos
  lr_schedule: cosine
  warmup: 200
