#!/usr/bin/env bash
# KataGo's network (no search) against GNU Go 10 and Pachi 5000: 20 games per pair, Elo table.
# ~13 min on 2 CPU cores. Needs `videoworld engines --install` (GNU Go, Pachi, the katanet network).
set -euo pipefail
OUT=${1:-runs/out/katanet-tournament}
GAMES=${GAMES:-20}
videoworld tournament --players katanet,gnugo:10,pachi:5000 --games-per-pair "$GAMES" --out "$OUT" \
  --workers "${WORKERS:-1}"
python benchmarks/katanet.py --positions 16
