#!/usr/bin/env bash
# The joint robot benchmark on CPU (2 cores, <= 100 min): the 6 tabletop and the 6 Meta-World tasks trained
# together (one data set; the tokenizer, LDM and transformers shared; an IDM per pipeline), 30 demos per
# task (8 per task keep their actions), the tiny presets at 600 steps per training stage, then every policy on 30 held-out seeds per task
# (episodes cut at 150 control steps: the tabletop's limit, 1.7x the slowest Meta-World expert's mean of 88)
# and 20 CALVIN-style 5-task chains per policy on the tabletop. Resumable: rerun the same command.
set -euo pipefail
OUT=${1:-runs/out/robot-joint}
TASKS=push_block_left,push_block_right,open_drawer,close_drawer,turn_on_light,turn_off_light
TASKS=$TASKS,drawer-open,drawer-close,window-open,window-close,button-press,push
videoworld robot pipeline --tasks "$TASKS" --episodes "${EPISODES:-30}" --labelled "${LABELLED:-96}" --steps "${STEPS:-600}" \
  --vocab "${VOCAB:-compact}" --eval-episodes "${EVAL_EPISODES:-30}" --eval-max-steps "${MAX_STEPS:-150}" \
  --chains "${CHAINS:-20}" --out "$OUT"
