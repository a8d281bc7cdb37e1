#!/usr/bin/env bash
# `make demo`: the project's main job on an embedded default, with no data from outside — render labeled
# synthetic video in the virtual world (pvm synth), train a small PVM tracker on it (pvm train
# --supervised, Experiment 1), benchmark it against the baselines on held-out synthetic sequences
# (pvm bench, HTML report and annotated videos), and put it on the robot (pvm approach, Experiment 3).
# About 4-6 minutes on 2 cores (238 s measured while other builds shared them). PVM_DEMO_STEPS,
# PVM_DEMO_OUT and PVM_DEMO_MODEL override the defaults.
set -euo pipefail
pvm=${1:-build/pvm}
out=${PVM_DEMO_OUT:-runs/demo}
steps=${PVM_DEMO_STEPS:-120000}
model=${PVM_DEMO_MODEL:-model_zoo/small.json}
if [[ ! -x $pvm ]]; then
  echo "demo: $pvm is missing — build it first (make demo builds it)" >&2
  exit 1
fi
if ((steps < 3)); then
  echo "demo: PVM_DEMO_STEPS=$steps is too small — use at least 3 (default 120000)" >&2
  exit 1
fi
start=$SECONDS
# This demo's own outputs from an earlier run are replaced (nothing else under $out is touched).
rm -rf "$out/train" "$out/bench" "$out/approach"
mkdir -p "$out"

echo "== 1/4 rendering labeled synthetic video in the virtual world (pvm synth)"
"$pvm" synth --scenes 6 --frames 300 --size 96 --seed 1 --out "$out/synth_train"
"$pvm" synth --scenes 2 --frames 300 --size 96 --seed 1001 --out "$out/synth_test"
echo

echo "== 2/4 training a small PVM tracker on it for $steps steps (pvm train --supervised)"
"$pvm" info "$model"
third=$((steps / 3))
# The readouts learn at 0.002 (the paper's 0.00001 is for runs of millions of steps).
"$pvm" train --model "$model" --supervised --supervised-rate 0.002 --data "$out/synth_train" --steps "$steps" \
  --log-every 10000 --snapshot-every "$third" --out "$out/train"
echo

echo "== 3/4 benchmarking it against the baselines on held-out sequences (pvm bench)"
snaps=""
for s in "$out"/train/snapshot_*.pvm; do
  [[ -f $s ]] && snaps+="pvm:$s,"
done
# The last step is a periodic one when --steps is a multiple of the interval: its snapshot is final.pvm's twin.
[[ -f $(printf '%s/train/snapshot_%010d.pvm' "$out" "$steps") ]] || snaps+="pvm:$out/train/final.pvm,"
"$pvm" bench --trackers "${snaps}null,center,csrt,gt_perturbed,hs" \
  --data "$out/synth_test" --out "$out/bench" --videos
echo

echo "== 4/4 Experiment 3: the robot approaches the ball, steered by each tracker (pvm approach)"
# A trial the tracker fails runs the full 20 simulated seconds, so the demo runs 6 trials of each.
"$pvm" approach --tracker "pvm:$out/train/final.pvm,gt,csrt" --trials 6 --seed 1 --videos 1 --out "$out/approach"
echo

echo "== done in $((SECONDS - start)) s"
echo "   report:      $out/bench/report.html   (open it in a browser)"
echo "   videos:      $out/bench/videos/ and $out/approach/videos/"
echo "   data:        $out/synth_train/manifest.json, $out/synth_test/manifest.json"
echo "   snapshot:    $out/train/final.pvm (inspect: $pvm info $out/train/final.pvm)"
echo "   Experiment 3 $out/approach/summary.csv"
