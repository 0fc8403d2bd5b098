#!/usr/bin/env bash
# The robot pipeline in CALVIN's own simulator on CPU (2 cores; needs `make calvin CALVIN=...`): scene D, the
# static camera at 64 px rendered by TinyRenderer (CALVIN's physics and scene; ENV=calvin renders through EGL
# as CALVIN does, ~2.6x slower on a CPU), the 11 tasks with scripted experts, 10 demos per task (3 per task
# keep their actions), the tiny presets at 600 steps per training stage, then every policy on 10 held-out
# seeds per task (episodes cut at 120 control steps, 2.2x the slowest expert's 55) and 10 chains of 5
# instructions per policy drawn as CALVIN's evaluation draws them (360 steps per instruction, CALVIN's limit).
# The behaviour-cloning reference trains by its own `cpu` recipe (64 px, 3,000 steps, frames shifted; BC_PRESET=tiny
# for the 600-step one). ORACLE_PRESET=cpu-oracle trains the action-oracle by its own recipe (the camera frame read at
# each <act>, the plan regressed, 2,000 steps: ~46 min of one core more; 47.6% against 17.6% without the frames in
# RESULTS.md); ORACLE_PRESET=cpu-oracle-camera reads the plan beside the camera frame's feature as well (at 6,000
# steps 70.0% against 58.2%). IDM_PRESET=cpu trains both IDMs by their own recipe (the 64 px camera frame, the BC reference's width,
# frames shifted, 3,000 x 32). Resumable: rerun the same command.
set -euo pipefail
OUT=${1:-runs/out/robot-calvin}
TASKS=open_drawer,close_drawer,move_slider_left,move_slider_right,turn_on_lightbulb,turn_off_lightbulb
TASKS=$TASKS,turn_on_led,turn_off_led,push_red_block_left,push_red_block_right,lift_red_block_table
videoworld robot pipeline --env "${ENV:-calvin-tiny}" --tasks "$TASKS" --episodes "${EPISODES:-10}" \
  --labelled "${LABELLED:-33}" --steps "${STEPS:-600}" --eval-episodes "${EVAL_EPISODES:-10}" \
  --eval-max-steps "${MAX_STEPS:-120}" --chains "${CHAINS:-10}" --bc-preset "${BC_PRESET:-cpu}" \
  ${ORACLE_PRESET:+--oracle-preset "$ORACLE_PRESET"} ${IDM_PRESET:+--idm-preset "$IDM_PRESET"} --out "$OUT"
