#!/usr/bin/env bash
# Train the tiny models on a Video-GoBench folder, on a CPU: tokenizer -> LDM -> tokens -> transformers.
#   bash runs/tiny_models.sh GOBENCH_DIR OUT_DIR
# Every step resumes: rerunning after a kill continues where the last checkpoint left off.
set -euo pipefail
cd "$(dirname "$0")/.."
VW=${VW:-.venv/bin/videoworld}
GB=${1:?usage: tiny_models.sh GOBENCH_DIR OUT_DIR}
OUT=${2:?usage: tiny_models.sh GOBENCH_DIR OUT_DIR}
TSTEPS=${TRANSFORMER_STEPS:-400}
LSTEPS=${LDM_STEPS:-1000}
ISTEPS=${IDM_STEPS:-500}
mkdir -p "$OUT"
step() { echo; echo "== $* =="; }
train() { # train TASK OUTDIR ARGS...: a fresh run, or resume one that has checkpoints
  local task=$1 dir=$2; shift 2
  if [ -d "$dir/checkpoints" ]; then $VW train "$task" --out "$dir" --resume --no-progress "$@"
  else $VW train "$task" --out "$dir" --no-progress "$@"; fi
}

step "frame tokenizer (tiny: 32 px, 16 tokens per frame), held-out games: the test games"
train tokenizer "$OUT/tokenizer" --preset tiny --data "$GB/train" --val-data "$GB/test_games"
$VW eval tokenizer --checkpoint "$OUT/tokenizer" --data "$GB/test_games" --json

step "latent dynamics model (tiny: H=5 codes per move)"
train ldm "$OUT/ldm" --preset tiny --steps "$LSTEPS" --data "$GB/train" --val-data "$GB/test_games"

step "tokens of the training and the test games (frozen tokenizer + LDM)"
$VW tokenize --tokenizer "$OUT/tokenizer" --ldm "$OUT/ldm" --data "$GB/train" --out "$OUT/tokens/train" --no-progress
$VW tokenize --tokenizer "$OUT/tokenizer" --ldm "$OUT/ldm" --data "$GB/test_games" --out "$OUT/tokens/test" --no-progress

for layout in videoworld video; do
  step "transformer (tiny), layout $layout"
  train transformer "$OUT/transformer-$layout" --preset tiny --layout "$layout" --steps "$TSTEPS" \
    --tokens "$OUT/tokens/train" --val-tokens "$OUT/tokens/test"
done

step "inverse dynamics model on a small labelled subset (20 games)"
train idm "$OUT/idm" --preset tiny --steps "$ISTEPS" --data "$GB/train" --ldm "$OUT/ldm" --labelled 20 --val-data "$GB/test_games"
