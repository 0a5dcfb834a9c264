#!/usr/bin/env bash
# Arm W: stage 5's whole lineage (models/README.md, "How it was made") at model.nf 18, the
# width of arm R. Why: R, the same width trained from scratch in one run, beat stage 5 on
# every short-buffer validation row, but its 4- and 8-step outputs on the real Astyx frames
# were worse than its 1 step, on the frames it trained on too, where stage 5's staged
# lineage (no teacher, then the _sharp distillation, then short fine-tunes) learnt them
# (docs/tuning/wide_base_2026-12-24.md). Every stage resumes from its own checkpoint, so the
# script can be stopped and rerun at any time; about 2 hours on the 2 AVX2 cores.
#   benchmarks/wide_lineage.sh            # -> runs/wide_lineage/s5/last.pt
# Rule, written before the run: s5 is read as arm R was as the router's base
# (docs/tuning/wide_base_2026-12-24.md, the second rule: its own thresholds by
# benchmarks/base_threshold_sweeps.sh, the high mount's single frame on Astyx 300-399), and
# also on Astyx 300-399 with 2 and 4 steps, each within 2 % of its 1 step; then
# data/sim5/check7_low, with 1 and 2 frames, once.
# Run and read on 2026-12-24 (45 min in bf16 on an AVX512-BF16 EPYC): it fails at both
# mounts, docs/tuning/arm_w_2026-12-24.md; check7_low was not read.
set -euo pipefail
w=runs/wide_lineage
stage() {  # name, config, init_from ("" for none), extra train arguments
    local name=$1 cfg=$2 init=$3
    shift 3
    local args=(--config "$cfg" --no-progress --set model.nf=18 --set "train.out_dir=$w/$name" "$@")
    if [ -n "$init" ]; then args+=(--set "train.init_from=$init"); fi
    if [ -f "$w/$name/last.pt" ]; then args+=(--resume); fi
    echo "== $name $(date +%T)"
    radar-diffusion train "${args[@]}"
}
stage s1 config/train_fast.yaml "" --set train.iterations=6000
stage s2 config/train_fast_base.yaml "$w/s1/last.pt"
stage s3 config/train_fast_distill.yaml "$w/s2/last.pt"
stage s4 config/train_fast_attr.yaml "$w/s3/last.pt" --set 'model.input_channels=[range,mount,history]'
stage s5 config/train_fast_delft1_both.yaml "$w/s4/last.pt"
