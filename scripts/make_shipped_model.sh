#!/usr/bin/env bash
# Rebuild the shipped model efgcn/models/synth-b from scratch: the synthetic DVS shapes data
# set, the default Base training (float, QAT, export, integer evaluation), then the bundle
# copied into the package. Training is deterministic on one CPU thread (tests/test_train.py
# checks an interrupted-and-resumed run against an uninterrupted one byte for byte), so this
# reproduces the shipped files. About 10-15 min on 2 cores.
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
cd "$here"
efgcn=".venv/bin/efgcn"
work=${1:-out/shipped-model}
rm -rf "$work"
"$efgcn" data synth "$work/data" --no-progress
"$efgcn" train --root "$work/data" --out "$work/run" --cache "$work/cache" --no-progress
cp "$work/run/bundle/manifest.json" "$work/run/bundle/params.npz" efgcn/models/synth-b/
chmod 644 efgcn/models/synth-b/*
echo "efgcn/models/synth-b rebuilt from $work/run (metrics: $work/run/metrics.json)"
