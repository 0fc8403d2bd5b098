#!/usr/bin/env bash
# The full robot benchmark on one GPU (paper presets, Sec. 5): every task of both environments trained
# jointly (one data set, one set of models), evaluated in each environment, with CALVIN-style 5-task
# chains of every policy on the tabletop. Demonstrations are recorded on the CPU cores
# (about 1.3 s per tabletop episode, 2.8 s per Meta-World episode on one core); training uses CUDA with
# bf16 autocast. Every stage resumes: rerun the same command after an interruption.
set -euo pipefail
OUT=${1:-runs/out/robot-paper}
TASKS=push_block_left,push_block_right,open_drawer,close_drawer,turn_on_light,turn_off_light
TASKS=$TASKS,drawer-open,drawer-close,window-open,window-close,button-press,push
videoworld robot pipeline --tasks "$TASKS" --preset paper --episodes "${EPISODES:-500}" \
  --labelled "${LABELLED:-600}" --image-size 256 --eval-episodes "${EVAL_EPISODES:-100}" \
  --chains "${CHAINS:-200}" --out "$OUT"
