#!/usr/bin/env bash
# The tiny robot pipeline on CPU for one task family (the lamp: turn_on_light / turn_off_light):
# 40 expert demos per task (16 episodes keep their actions), tokenizer, LDM (H = 10), three transformers
# (VideoWorld, video-only, action-oracle), two IDMs, 20 closed-loop episodes per task and policy.
# Resumable (rerun the same command). Other families: TASKS=open_drawer,close_drawer.
set -euo pipefail
OUT=${1:-runs/out/robot-tiny}
videoworld robot pipeline --tasks "${TASKS:-turn_on_light,turn_off_light}" --episodes "${EPISODES:-40}" \
  --labelled "${LABELLED:-16}" --eval-episodes "${EVAL_EPISODES:-20}" --out "$OUT"
