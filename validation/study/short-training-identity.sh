#!/usr/bin/env bash
# usage: short-training-identity.sh PYTHON OUTROOT: a short study-settings training of two cells,
# seed 100, with the package PYTHON imports; prints the sha256 of each model and curve
set -euo pipefail
py=$1; out=$2
for cell in 0:-10:NG 50:+1:B; do
  "$py" -m bonus_her.cli train --cell $cell --out "$out/$cell" --config "$(dirname "$0")/short-training.yaml" --seed 100 --checkpoint-dir "$out/ckpt-$cell" > "$out/$cell.log" 2>&1
done
sha256sum "$out"/*/model.safetensors "$out"/*/curve.csv
