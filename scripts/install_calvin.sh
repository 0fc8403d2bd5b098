#!/usr/bin/env bash
# Install CALVIN's simulator (calvin_env, MIT, not on the package index) into the project's venv.
# usage: scripts/install_calvin.sh SOURCE [VENV_BIN]
#   SOURCE: a calvin_env checkout (installed editable in place), a `git archive` tarball (.tar.gz), or a git URL
#           such as https://github.com/mees/calvin_env (cloned without its tacto submodule, which the static
#           and gripper cameras do not need); archives and clones go to VENV/src/calvin_env.
# calvin_env must stay editable: its conf/ and data/ folders sit beside the package, not inside it.
set -euo pipefail
SRC=${1:?usage: $0 SOURCE [VENV_BIN] (a calvin_env folder, .tar.gz archive or git URL)}
BIN=${2:-.venv/bin}
DEST="$(dirname "$BIN")/src/calvin_env"
if [ -d "$SRC" ]; then
  DEST=$(cd "$SRC" && pwd)
elif [ -f "$SRC" ]; then
  rm -rf "$DEST" "$DEST.partial" && mkdir -p "$DEST.partial"
  tar -xzf "$SRC" -C "$DEST.partial"
  top=$(find "$DEST.partial" -mindepth 1 -maxdepth 1 -type d | head -n 1)
  [ -f "$top/setup.py" ] || { echo "$SRC: no calvin_env source tree (setup.py) inside" >&2; exit 2; }
  mv "$top" "$DEST" && rm -rf "$DEST.partial"
else
  rm -rf "$DEST" && git clone -q --depth 1 "$SRC" "$DEST"
fi
[ -f "$DEST/conf/config_data_collection.yaml" ] || { echo "$DEST: not calvin_env (no conf/config_data_collection.yaml)" >&2; exit 2; }
"$BIN/pip" install -q "gym==0.26.2" hydra-core hydra-colorlog omegaconf numpy-quaternion opencv-python-headless gitpython
"$BIN/pip" install -q --no-deps -e "$DEST"
"$BIN/python" -c "from videoworld.robot.calvin_sim import available; assert available(), 'calvin_env does not import'"
echo "calvin_env installed from $SRC ($DEST)"
