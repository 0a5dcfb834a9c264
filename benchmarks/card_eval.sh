#!/usr/bin/env bash
# The default model card's validation runs for one model file: the steps frontier, then every
# row of the 1-frame / 5-frame table with raw radar and the classical rows. With several
# models (the default first), each row also compares them frame by frame. The low-mount
# 5-frame sets are also pooled (OUT/pooled_low_5.md, benchmarks/clip_pooled.py).
#   benchmarks/card_eval.sh MODEL [MODEL ...] OUT
# Needs the simulated sets of models/README.md (data/sim5, data/sim_open, data/sim_delft) and
# data/astyx; the View-of-Delft guard needs ../shared/data/vod_example_set. Never touches the
# reserved Astyx frames (400-545): the card's held-out run is its own command.
# ONLY="val_low_1 astyx ...": run only those rows (e.g. the rows a new base network changes;
# a routed file's full-buffer rows are its full-buffer network's, bit for bit).
set -euo pipefail
models=("${@:1:$#-1}")
out=${!#}
mkdir -p "$out"
ev() {  # name, evaluate arguments
    local name=$1
    shift
    if [ -n "${ONLY:-}" ] && [[ " $ONLY " != *" $name "* ]]; then
        return 0
    fi
    echo "== $name $(date +%T)"
    radar-diffusion evaluate --model "${models[@]}" --threads 2 --figures 2 "$@" --out "$out/$name" \
        > "$out/$name.log" 2>&1
    grep "^| " "$out/$name/summary.md" | cut -d'|' -f2,3,5,11 | head -9
}
astyx=data/astyx/dataset_astyx_hires2019
ev steps_astyx --no-classical --dataset $astyx --frames 300:400 --steps 1 2 4 8
for s in val_low val_high check_low check2_high; do
    ev steps_$s --no-classical --dataset data/sim5/$s --history 5 --every 4 --steps 1 2 4 8
done
ev val_low_5 --dataset data/sim5/val_low --history 5
ev check_low_5 --dataset data/sim5/check_low --history 5
if [ -d data/sim5/check3_low ]; then  # made 2026-12-23 after stage 5 shipped
    ev check3_low_5 --dataset data/sim5/check3_low --history 5
fi
# The low-mount 5-frame sets pooled, the interval over whole clips (a clip's frames share a street)
if [ -d "$out/val_low_5" ] && [ -d "$out/check_low_5" ]; then
    pooled=("$out/val_low_5" "$out/check_low_5")
    if [ -d "$out/check3_low_5" ]; then pooled+=("$out/check3_low_5"); fi
    python benchmarks/clip_pooled.py "${pooled[@]}" > "$out/pooled_low_5.md"
    echo "== pooled_low_5"
    grep "^| model" "$out/pooled_low_5.md" | cut -d'|' -f2-5
fi
ev val_low_3 --dataset data/sim5/val_low --history 3 --every 4
ev val_low_1 --dataset data/sim5/val_low --history 1 --every 4
ev val_high_5 --dataset data/sim5/val_high --history 5
ev check2_high_5 --dataset data/sim5/check2_high --history 5
ev check_high_5 --dataset data/sim5/check_high --history 5
ev val_high_3 --dataset data/sim5/val_high --history 3 --every 4
ev val_high_1 --dataset data/sim5/val_high --history 1 --every 4
ev astyx --dataset $astyx --frames 300:400
if [ -d ../shared/data/vod_example_set ]; then
    ev vod --dataset ../shared/data/vod_example_set --history 1
fi
for s in open delft; do
    ev ${s}_low_5 --dataset data/sim_$s/val_low --history 5
    ev ${s}_low_1 --dataset data/sim_$s/val_low --history 1
done
