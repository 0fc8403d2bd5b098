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

step "tiny models on the tiny set: tokenizer, LDM, tokens, transformers (videoworld and video-only), IDM"
LDM_STEPS=${LDM_STEPS:-400} TRANSFORMER_STEPS=${TRANSFORMER_STEPS:-250} IDM_STEPS=${IDM_STEPS:-200} bash runs/tiny_models.sh "$OUT/gobench" "$OUT/models"

step "Video-GoBench metrics on the tiny test set: the tiny models, the pretrained agents shipped with the package, gnugo:1"
PRETRAINED="videoworld:pretrained video:pretrained state:pretrained"
for p in "videoworld:$OUT/models/transformer-videoworld@retries=3" "video:$OUT/models/transformer-video@retries=3" \
         $PRETRAINED gnugo:1; do
  name=${p%%:*}; [ "${p#*:}" = pretrained ] && name=pretrained-$name
  $VW eval gobench --player "$p" --testset "$OUT/gobench/testset" --no-progress --out "$OUT/eval/$name"
done

step "a short tournament: the tiny models and the pretrained agents against random and gnugo:1 (Table 1 rows)"
$VW tournament --players "random,gnugo:1,videoworld:$OUT/models/transformer-videoworld@retries=3,video:$OUT/models/transformer-video@retries=3,${PRETRAINED// /,}" \
  --versus random,gnugo:1 --games-per-pair 2 --max-moves 80 --scorer gnugo:1 --anchor gnugo:1=2000 \
  --out "$OUT/tournament" --no-progress --metrics "$(ls "$OUT"/eval/*/metrics.json | paste -sd,)"

step "oracle re-annotation of the training games (gnugo:1 on CPU; gnugo:10 or pachi for real sets), as the paper re-annotates human games"
$VW gobench annotate --games "$OUT/gobench/train" --out "$OUT/gobench/train-oracle" --oracle gnugo:1

step "the report: models, generated frames, decoded codes, code maps (UMAP), interventions, Table 1"
echo "demo pipeline finished in $(( $(date +%s) - t0 )) s; outputs in $OUT/"
$VW report "$OUT"
