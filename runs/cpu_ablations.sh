#!/usr/bin/env bash
# Ablations of the `cpu` recipe, one change each against its videoworld agent (same tokens, IDM, seeds,
# steps and test positions): run after runs/cpu_recipe.sh with the same OUT.
#   bash runs/cpu_ablations.sh [OUT]
#   - context codes from the true future (the train/play mismatch, fixed by default), --context-codes future
#   - frame codes by FSQ digit instead of the compact table, --vocab digits
# Each variant: OUT/ablations/<name>/ (transformer run) and OUT/eval/<name>/metrics.json; resumable.
set -euo pipefail
cd "$(dirname "$0")/.."
VW=${VW:-.venv/bin/videoworld}
GB=${GB:-data/gobench-cpu}
OUT=${1:-runs/out/cpu}
TSTEPS=${TRANSFORMER_STEPS:-3000}
[ -d "$OUT/tokens/train" ] || { echo "run runs/cpu_recipe.sh $OUT first" >&2; exit 2; }
variant() { # variant NAME LAYOUT IDM TRAIN-ARGS...
  local name=$1 layout=$2 idm=$3 dir=$OUT/ablations/$1; shift 3
  if [ ! -f "$dir/done" ]; then
    if [ -d "$dir/checkpoints" ]; then set -- --resume "$@"; fi
    $VW train transformer --out "$dir" --preset cpu --layout "$layout" --steps "$TSTEPS" --tokens "$OUT/tokens/train" \
      --val-tokens "$OUT/tokens/test" --no-progress "$@"
    touch "$dir/done"
  fi
  [ -f "$OUT/eval/$name/metrics.json" ] || $VW eval gobench --testset "$GB/testset" --no-progress --out "$OUT/eval/$name" \
    --player "$layout:$dir@reader=idm@idm=$idm@retries=3"
}
variant videoworld-future-codes videoworld "$OUT/idm" --context-codes future
variant videoworld-digits videoworld "$OUT/idm" --vocab digits
variant video-digits video "$OUT/idm-frames" --vocab digits
echo "ablations finished: $OUT/eval/{videoworld-future-codes,videoworld-digits,video-digits}"
