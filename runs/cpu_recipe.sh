#!/usr/bin/env bash
# The `cpu` recipe: VideoWorld on the committed cpu Video-GoBench (data/gobench-cpu), 2 CPU cores.
#   bash runs/cpu_recipe.sh [OUT]          (default runs/out/cpu)
# the reference policy (a residual CNN on the true board: what this compute buys when the board is given)
# -> tokenizer -> LDM -> tokens -> transformers (videoworld, video, state) -> IDMs (10% of the games labelled)
# -> Video-GoBench metrics on the 600 test positions (and the code-1 intervention) -> learning curves
# -> a tournament against random and gnugo:1, katanet playing as the fixed anchor (2700).
# Every stage resumes or is skipped when its output exists: rerunning after a kill, or after changing a
# later stage, redoes only what is missing. Wall time per stage goes to OUT/stages.tsv.
set -euo pipefail
cd "$(dirname "$0")/.."
VW=${VW:-.venv/bin/videoworld}
GB=${GB:-data/gobench-cpu}
OUT=${1:-runs/out/cpu}
GAMES=${GAMES:-1500}              # training games tokenized for the transformers (a prefix of the store)
LABELLED=${LABELLED:-400}         # IDM: games with move labels (10% of the 4,059)
TSTEPS=${TRANSFORMER_STEPS:-3000}  # videoworld and video; state: the same training tokens (windows 3.75x longer)
SSTEPS=${STATE_STEPS:-$(( TSTEPS * 68 / 255 ))}
CURVE=${CURVE_POSITIONS:-150}      # test positions per checkpoint in the learning curves
GPP=${GAMES_PER_PAIR:-40}
mkdir -p "$OUT"
step() { echo; echo "== $* =="; }
timed() { # timed NAME CMD...: run, append the wall time to stages.tsv
  local name=$1 t0; shift; t0=$(date +%s); "$@"; printf '%s\t%s\n' "$name" "$(( $(date +%s) - t0 ))" >> "$OUT/stages.tsv"
}
train() { # train TASK OUTDIR ARGS...: a fresh run, resume one with checkpoints, skip a finished one
  local task=$1 dir=$2; shift 2
  [ -f "$dir/done" ] && { echo "$dir: done"; return 0; }
  if [ -d "$dir/checkpoints" ]; then $VW train "$task" --out "$dir" --resume --no-progress "$@"
  else $VW train "$task" --out "$dir" --no-progress "$@"; fi
  touch "$dir/done"
}
evaluate() { # evaluate NAME PLAYER: Video-GoBench metrics on the test set, skipped when done
  [ -f "$OUT/eval/$1/metrics.json" ] || $VW eval gobench --player "$2" --testset "$GB/testset" --no-progress \
    --out "$OUT/eval/$1"
}

step "the reference policy (cpu preset: 6 residual blocks x 64 channels on board planes, 1,000 steps x 256)"
timed policy train policy "$OUT/policy" --preset cpu --data "$GB/train" --val-data "$GB/test_games"

step "frame tokenizer (cpu preset), then its board recovery on the test games"
timed tokenizer train tokenizer "$OUT/tokenizer" --preset cpu --data "$GB/train" --val-data "$GB/test_games"
[ -f "$OUT/tokenizer/eval_test_games.json" ] || \
  $VW eval tokenizer --checkpoint "$OUT/tokenizer" --data "$GB/test_games" --json > "$OUT/tokenizer/eval_test_games.json"
cat "$OUT/tokenizer/eval_test_games.json"

step "latent dynamics model (cpu preset, H=5)"
timed ldm train ldm "$OUT/ldm" --preset cpu --data "$GB/train" --val-data "$GB/test_games"

step "tokens: the first $GAMES training games and the test games (play-time codes one step back)"
for split in train test; do
  data=$GB/train; [ $split = test ] && data=$GB/test_games
  [ -f "$OUT/tokens/$split/complete" ] && continue
  timed "tokens-$split" $VW tokenize --tokenizer "$OUT/tokenizer" --ldm "$OUT/ldm" --data "$data" \
    --out "$OUT/tokens/$split" --context-depth 1 $([ $split = train ] && echo --max-games "$GAMES") --no-progress
  touch "$OUT/tokens/$split/complete"
done

# state: boards as the side to move sees them, read whole, the move read at the cells, the loss on the move
for layout in videoworld video state; do
  steps=$TSTEPS; opts=(--preset cpu)
  [ $layout = state ] && { steps=$SSTEPS; opts=(--preset cpu-cells --loss-balance codes --symmetries --relative); }
  step "transformer (${opts[*]}), layout $layout, $steps steps"
  timed "transformer-$layout" train transformer "$OUT/transformer-$layout" "${opts[@]}" --layout "$layout" \
    --steps "$steps" --ckpt-every $(( steps / 4 )) --tokens "$OUT/tokens/train" --val-tokens "$OUT/tokens/test"
done

step "inverse dynamics models on $LABELLED labelled games: frames + codes (videoworld), frames only (video)"
timed idm train idm "$OUT/idm" --preset cpu --ldm "$OUT/ldm" --data "$GB/train" --labelled "$LABELLED" \
  --val-data "$GB/test_games"
timed idm-frames train idm "$OUT/idm-frames" --preset cpu-frames --data "$GB/train" --labelled "$LABELLED" \
  --val-data "$GB/test_games"

VWP="videoworld:$OUT/transformer-videoworld@reader=idm@idm=$OUT/idm@retries=3"
VP="video:$OUT/transformer-video@reader=idm@idm=$OUT/idm-frames@retries=3"
SP="state:$OUT/transformer-state@retries=3"
PP="policy:$OUT/policy@retries=3"
step "Video-GoBench metrics on the 600 test positions (first sample and after 3 resamples)"
t0=$(date +%s)
evaluate videoworld "$VWP"
evaluate video "$VP"
evaluate state "$SP"
evaluate policy "$PP"
evaluate videoworld-code1-random "$VWP@intervene=1"
evaluate gnugo1 gnugo:1
evaluate random random
printf 'eval\t%s\n' "$(( $(date +%s) - t0 ))" >> "$OUT/stages.tsv"

step "learning curves: every checkpoint on the first $CURVE test positions"
t0=$(date +%s)
$VW eval curve --run "$OUT/transformer-videoworld" --testset "$GB/testset" --limit "$CURVE" \
  --options "@reader=idm@idm=$OUT/idm@retries=3"
$VW eval curve --run "$OUT/transformer-video" --testset "$GB/testset" --limit "$CURVE" \
  --options "@reader=idm@idm=$OUT/idm-frames@retries=3"
$VW eval curve --run "$OUT/transformer-state" --testset "$GB/testset" --limit "$CURVE" --options "@retries=3"
$VW eval curve --run "$OUT/policy" --testset "$GB/testset" --limit "$CURVE" --options "@retries=3"
printf 'curves\t%s\n' "$(( $(date +%s) - t0 ))" >> "$OUT/stages.tsv"

step "a tournament: each learned agent and katanet against random and gnugo:1 (katanet anchors at 2700)"
timed tournament $VW tournament --players "random,gnugo:1,katanet,$VWP,$VP,$SP,$PP" --versus random,gnugo:1 \
  --games-per-pair "$GPP" --max-moves 200 --scorer katanet --out "$OUT/tournament" --no-progress \
  --metrics "$OUT/eval/videoworld/metrics.json,$OUT/eval/video/metrics.json,$OUT/eval/state/metrics.json,$OUT/eval/policy/metrics.json,$OUT/eval/gnugo1/metrics.json,$OUT/eval/random/metrics.json"

step "the run report"
ln -sfn "$(realpath "$GB")" "$OUT/gobench"
$VW report "$OUT" --no-probes
echo "cpu recipe finished; stages (s):"; cat "$OUT/stages.tsv"
