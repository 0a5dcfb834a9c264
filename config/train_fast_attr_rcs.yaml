# The RCS/Doppler ablation's arm with attributes, again, on data whose RCS statistics match
# the real sets (the simulator's flat-surface RCS offset, docs/simulator.md "Radar
# attributes"): config/train_fast_attr.yaml with the same seeds' data made again by the
# current simulator into data/rcs/ (only the RCS column differs from data/sim5/:
#   radar-diffusion simulate --out data/rcs/train_low --frames 600 --clips 12 --sim-seed 4201 --profile vod
#   ... sim_vod_train (3101, vod), train_high (4202, astyx), val_low, val_high as in models/README.md)
# and its own pair cache. The arm without attributes reads no RCS, so it is the shipped model.
#   radar-diffusion train --config config/train_fast_attr_rcs.yaml [--resume]
extends: train_fast_attr.yaml
train:
  data:
  - data/astyx/dataset_astyx_hires2019#0:300
  - data/astyx/dataset_astyx_hires2019#0:300
  - data/astyx/dataset_astyx_hires2019#0:300
  - data/astyx/dataset_astyx_hires2019#0:300
  - data/astyx/dataset_astyx_hires2019#0:300
  - data/astyx/dataset_astyx_hires2019#0:300
  - data/rcs/sim_vod_train
  - data/rcs/train_low
  - data/rcs/train_high
  - data/rcs/sim_vod_train@1
  - data/rcs/train_high@1
  - data/rcs/train_low@3
  val_data: [data/rcs/val_low]
  out_dir: runs/abl_attr_rcs
  cache_dir: cache_rcs
