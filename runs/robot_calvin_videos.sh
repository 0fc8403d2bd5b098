#!/usr/bin/env bash
# VideoWorld and video-only on 439 videos of CALVIN's simulator (40 demonstrations per task, scene D, TinyRenderer
# at 64 px; the tiny tokenizer and LDM trained on the 110 of 10 per task), the transformers at 3,000 steps, their
# IDMs trained on what the transformers imagine at play (`robot imagine`, `train robot_idm --imagined`, episodes
# 395-427: 3 per task the transformers held out) beside IDMs trained on the same episodes' true clips, then
# CALVIN's protocol on each (30 held-out seeds per task, 120 steps an episode). RESULTS.md: "The IDM trained on
# what it reads at play". Needs `make calvin CALVIN=...`.
#
#   bash runs/robot_calvin_videos.sh OUT [STAGE ...]     (default: every stage, in order)
#
# Resumable: a finished stage is skipped (every output is written under a temporary name and renamed), a killed
# training resumes from its last checkpoint. Stages can run in two shells at once once their inputs exist (e.g.
# `transformer-video imagine-video idm-video-imagined idm-video-true` beside `transformer-videoworld
# imagine-videoworld idm-imagined`, OMP_NUM_THREADS=1 in each; `idm-true` needs `imagine-videoworld`'s file).
set -euo pipefail
OUT=${1:-runs/out/robot-calvin-videos}
shift || true
TASKS=open_drawer,close_drawer,move_slider_left,move_slider_right,turn_on_lightbulb,turn_off_lightbulb
TASKS=$TASKS,turn_on_led,turn_off_led,push_red_block_left,push_red_block_right,lift_red_block_table
STEPS=${STEPS:-3000}      # each transformer's schedule
EPISODES=${EPISODES:-30}  # closed-loop episodes per task and policy
IMAGINED=395-427          # the IDMs' episodes: 3 per task, in the transformers' held-out tenth (395-438)
READ=428-438              # imagined for the offline reading (no IDM trains on them)
mkdir -p "$OUT"

train() {  # RUN ARGS...: `videoworld train ARGS --out OUT/RUN`, skipped once it wrote summary.json
  local run=$OUT/$1
  shift
  [ -e "$run/summary.json" ] && return 0
  videoworld train "$@" --no-progress --out "$run" $([ -d "$run" ] && echo --resume)
}
once() {  # FILE COMMAND...: the command, skipped once FILE exists
  local file=$1
  shift
  [ -e "$file" ] || "$@"
}
evaluate() {  # NAME POLICY: CALVIN's protocol, the JSON kept as OUT/eval/NAME.json (temp name, then rename)
  local file=$OUT/eval/$1.json
  [ -e "$file" ] && return 0
  mkdir -p "$OUT/eval"
  videoworld robot eval --env calvin-tiny --policy "$2" --tasks "$TASKS" --episodes "$EPISODES" --max-steps 120 \
    --workers "${WORKERS:-1}" --no-progress --json > "$file.out"
  # the JSON from its opening line on (a simulator may print to stdout), checked, then renamed into place
  python -c 'import json, sys; t = open(sys.argv[1]).read(); i = 0 if t.startswith("{") else t.index("\n{") + 1
json.dump(json.loads(t[i:]), open(sys.argv[2], "w"), indent=1, sort_keys=True)' "$file.out" "$file.tmp"
  mv "$file.tmp" "$file" && rm "$file.out"
}
demos() {  # DIR EPISODES LABELLED
  once "$OUT/$1/demos.json" videoworld robot demos --env calvin-tiny --tasks "$TASKS" --episodes "$2" \
    --labelled "$3" --seed 0 --workers "${WORKERS:-2}" --no-progress --out "$OUT/$1"
}
imagine() {  # LAYOUT EPISODES FILE
  once "$OUT/$3" videoworld robot imagine --run "$OUT/transformer-$1" --data "$OUT/demos439" --episodes "$2" \
    --no-progress --out "$OUT/$3"
}
# an IDM: the 64 px recipe (`robot_idm/cpu`, `cpu-video` without codes), validation on the 110's held-out true
# clips; `--imagined-rate 0` reads only the file's episodes (their true clips), the row without the change
idm() {  # RUN LAYOUT RATE
  local codes=(--preset cpu --ldm "$OUT/ldm")
  [ "$2" = video ] && codes=(--preset cpu-video)
  train "$1" robot_idm "${codes[@]}" --data "$OUT/demos439" --imagined "$OUT/imagined-$2.npz" --imagined-rate "$3" \
    --val-data "$OUT/demos110"
}

stage() {
  case $1 in
    demos) demos demos110 10 33 && demos demos439 40 132 ;;
    tokenizer) train tokenizer robot_tokenizer --preset tiny --data "$OUT/demos110" --steps 600 --ckpt-every 600 \
                 --eval-every 600 ;;
    ldm) train ldm robot_ldm --preset tiny --data "$OUT/demos110" --steps 600 --ckpt-every 600 --eval-every 600 ;;
    tokens) once "$OUT/tokens439/robot_tokens.json" videoworld robot tokenize --tokenizer "$OUT/tokenizer" \
              --ldm "$OUT/ldm" --data "$OUT/demos439" --no-progress --out "$OUT/tokens439" ;;
    transformer-videoworld|transformer-video)
      train "$1" robot_transformer --preset tiny --layout "${1#transformer-}" --tokens "$OUT/tokens439" \
        --steps "$STEPS" --ckpt-every 500 --eval-every 250 --keep-checkpoints 8 ;;
    imagine-videoworld) imagine videoworld $IMAGINED imagined-videoworld.npz \
                          && imagine videoworld $READ imagined-videoworld-read.npz ;;
    imagine-video) imagine video $IMAGINED imagined-video.npz ;;
    idm-imagined) idm idm-imagined videoworld 1 ;;
    idm-true) idm idm-true videoworld 0 ;;
    idm-video-imagined) idm idm-video-imagined video 1 ;;
    idm-video-true) idm idm-video-true video 0 ;;
    eval-videoworld-imagined) evaluate videoworld-imagined "videoworld:$OUT/transformer-videoworld@idm=$OUT/idm-imagined" ;;
    eval-videoworld-true) evaluate videoworld-true "videoworld:$OUT/transformer-videoworld@idm=$OUT/idm-true" ;;
    eval-video-imagined) evaluate video-imagined "video:$OUT/transformer-video@idm=$OUT/idm-video-imagined" ;;
    eval-video-true) evaluate video-true "video:$OUT/transformer-video@idm=$OUT/idm-video-true" ;;
    *) echo "unknown stage: $1" >&2; exit 2 ;;
  esac
}

ALL=(demos tokenizer ldm tokens transformer-videoworld transformer-video imagine-videoworld imagine-video idm-imagined
     idm-true idm-video-imagined idm-video-true eval-videoworld-imagined eval-videoworld-true eval-video-imagined
     eval-video-true)
for s in "${@:-${ALL[@]}}"; do
  echo "[robot_calvin_videos] $s ($(date +%H:%M:%S))"
  stage "$s"
done
