#!/usr/bin/env bash
# The tiny end-to-end pipeline on a CPU (2 cores, minutes). Run through `make demo`.
set -euo pipefail
cd "$(dirname "$0")/.."
VW=.venv/bin/videoworld
OUT=${OUT:-demo_out}
mkdir -p "$OUT"
step() { echo; echo "== $* =="; }
t0=$(date +%s)

step "engines"
$VW engines

step "Video-GoBench, tiny preset: engine games, an oracle-annotated test set, statistics"
$VW gobench build --preset tiny --out "$OUT/gobench"

step "board video of the first training game"
$VW gobench render "$OUT/gobench/train" --index 0 --size 256 --out "$OUT/train_game0.gif"

step "dataset statistics (test states repeated in the training set)"
$VW gobench stats "$OUT/gobench/test_games" --against "$OUT/gobench/train" --plot "$OUT/stats.png"

step "a match through the project's GTP client: random vs gnugo:1"
$VW match --black random --white gnugo:1 --games 2 --scorer gnugo:1 --out "$OUT/match"

echo
echo "demo finished in $(( $(date +%s) - t0 )) s; outputs in $OUT/"
