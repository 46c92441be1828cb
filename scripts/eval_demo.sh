#!/usr/bin/env bash
# The evaluation figures of the README (docs/eval_*.png), from scratch: three quick training
# runs (TSHCT, QMIX, VDN; configs/quick.toml, seed 1), their curves overlaid (eval plot), a
# round-robin tournament of the three with the scripted and random teams (eval tournament),
# and one recorded match with its replay page (eval match --record, eval replay --html).
# Writes into results/demo (or $1). About 2–4 minutes on a 2-core machine.
set -euo pipefail
cd "$(dirname "$0")/.."
out="${1:-results/demo}"
mkdir -p "$out"
cargo build --release -p trainer -p eval
bin=target/release
for algo in tshct qmix vdn; do
    [ -f "$out/$algo/checkpoint/manifest.json" ] || "$bin/trainer" train --algo "$algo" --seed 1 --final-games 0 --out "$out/$algo"
done
"$bin/eval" plot "$out/tshct" "$out/qmix" "$out/vdn" --out "$out/plots"
"$bin/eval" tournament --entrant tshct="$out/tshct" --entrant qmix="$out/qmix" --entrant vdn="$out/vdn" \
    --entrant scripted --entrant random --games 2 --minutes 2 --seed 1 --out "$out/tournament"
"$bin/eval" match --home "$out/tshct" --away scripted --games 2 --minutes 2 --seed 1 \
    --record "$out/tshct_vs_scripted.replay" --out "$out/match"
"$bin/eval" replay "$out/tshct_vs_scripted.replay" --html "$out/tshct_vs_scripted.html"
echo "written to $out"
