#!/usr/bin/env bash
# The train-as-play ablation at a reduced size: the same videoworld model (frame codes by digit) trained on
# windows whose context codes a player can compute (the default) and on windows whose context codes come
# from the true future (--context-codes future, the leak), everything else equal: the shipped tokenizer,
# LDM and frames-only IDM (src/videoworld/pretrained), tokens of the first 400 training games, 1,500 steps,
# the first 300 test positions, 3 resamples. Resumable; ~45 minutes on 2 cores.
#   bash runs/train_as_play_ablation.sh [OUT]          (default runs/out/train-as-play)
set -euo pipefail
cd "$(dirname "$0")/.."
VW=${VW:-.venv/bin/videoworld}
GB=${GB:-data/gobench-cpu}
P=src/videoworld/pretrained
OUT=${1:-runs/out/train-as-play}
STEPS=${STEPS:-1500}
mkdir -p "$OUT"
[ -f "$OUT/tokens/complete" ] || { $VW tokenize --tokenizer $P/tokenizer.safetensors --ldm $P/ldm.safetensors \
  --data "$GB/train" --out "$OUT/tokens" --context-depth 1 --max-games 400 --no-progress; touch "$OUT/tokens/complete"; }
for v in play future; do
  d=$OUT/videoworld-$v
  if [ ! -f "$d/done" ]; then
    args=(--context-codes "$v"); [ -d "$d/checkpoints" ] && args+=(--resume)
    $VW train transformer --out "$d" --preset cpu --layout videoworld --vocab digits --steps "$STEPS" \
      --tokens "$OUT/tokens" --no-progress "${args[@]}"
    touch "$d/done"
  fi
  [ -f "$OUT/eval-$v/metrics.json" ] || $VW eval gobench --testset "$GB/testset" --limit 300 --no-progress \
    --out "$OUT/eval-$v" --player "videoworld:$d@reader=idm@idm=$P/idm.safetensors@retries=3"
done
echo "finished: $OUT/eval-{play,future}/metrics.json"
