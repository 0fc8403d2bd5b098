#!/usr/bin/env bash
# The paper's Go ablations (Sec. 5.5, Table 4) at paper size, one command per table, for a GPU machine.
# Each is resumable: rerun the same line after a failure. Usage: bash runs/ablation_paper.sh GOBENCH OUT
# (GOBENCH from `videoworld gobench build --preset paper`; its train-oracle/ from `gobench annotate`).
set -euo pipefail
GB=${1:?usage: ablation_paper.sh GOBENCH OUT}
OUT=${2:?usage: ablation_paper.sh GOBENCH OUT}
VW=${VW:-videoworld}

# Table 4a/b: how far ahead the latent codes look, and the code vocabulary
$VW ablate --gobench "$GB" --preset paper --out "$OUT/horizon" --vary ldm.horizon=1,3,5,10
$VW ablate --gobench "$GB" --preset paper --out "$OUT/levels" --vary ldm.levels=8x8x8x5x5x5,8x5x5x5,8x8x8
# codes as the only target vs codes + next frame; the video-only baseline
$VW ablate --gobench "$GB" --preset paper --out "$OUT/targets" --vary transformer.layout=videoworld,codes-only,video
# model size (Table 4d) and data source (Table 4e: games as played vs re-annotated by the oracle)
$VW ablate --gobench "$GB" --preset paper --out "$OUT/size" --vary transformer.preset=50m,150m,300m
# (a labelled copy made with `videoworld gobench annotate --games $GB/train --out $GB/train-oracle --oracle katago`)
$VW ablate --gobench "$GB" --preset paper --out "$OUT/data" \
  --vary "data=$GB/train,$GB/train-oracle+transformer.target=oracle"
