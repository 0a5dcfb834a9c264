set -euo pipefail
M=runs/cand_M.ts
ev() { local name=$1; shift; echo "== $name $(date +%T)"; radar-diffusion evaluate --model $M --no-classical --threads 2 --figures 0 "$@" --out runs/opM/$name > runs/opM/$name.log 2>&1; grep "^| model" runs/opM/$name/summary.md | head -6 | cut -d'|' -f2,3,5,11; }
ev high3 --dataset data/sim5/val_high --history 3 --every 4 --threshold-scales 1.0 1.1 1.2 1.3 1.4
ev high1 --dataset data/sim5/val_high --history 1 --every 4 --threshold-scales 1.0 1.1 1.2 1.3 1.4
ev open1 --dataset data/sim_open/val_low --history 1 --threshold-scales 0.9139784946 0.9354838710 0.9677419355 1.0
ev delft1 --dataset data/sim_delft/val_low --history 1 --threshold-scales 0.9139784946 0.9354838710 0.9677419355 1.0
ev low1 --dataset data/sim5/val_low --history 1 --every 4 --threshold-scales 0.9139784946 0.9354838710 0.9677419355 1.0
