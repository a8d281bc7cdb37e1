#!/usr/bin/env bash
# `make demo`: the project's main job on an embedded default — train a small PVM online on a real clip
# (OpenCV's sample videos, installed from Debian's opencv-doc package) and print its learning curve.
set -euo pipefail
pvm=${1:-build/pvm}
data=/usr/share/doc/opencv-doc/examples/data
if [[ ! -f $data/vtest.avi ]]; then
  echo "demo: $data/vtest.avi is missing — run scripts/install-deps.sh --demo (installs opencv-doc)" >&2
  exit 1
fi
out=${PVM_DEMO_OUT:-runs/demo}
steps=${PVM_DEMO_STEPS:-60000}
echo "== the model (pvm info model_zoo/small.json)"
"$pvm" info model_zoo/small.json
echo
echo "== training it for $steps steps on $data/vtest.avi + tree.avi (pvm train)"
"$pvm" train --model model_zoo/small.json --data "$data/vtest.avi" --data "$data/tree.avi" \
  --steps "$steps" --log-every 2000 --snapshot-every 1000000 --out "$out"
echo
echo "== done: snapshot $out/final.pvm, per-step log $out/train_log.csv"
echo "   inspect it:   $pvm info $out/final.pvm"
echo "   continue it:  $pvm train --resume $out/final.pvm --steps 100000 --out $out"
