#!/usr/bin/env bash
# ctest driver of the dashboard browser test: installs playwright-core into the build folder on first
# run (npm), starts a tiny training with --dashboard, runs dashboard_test.cjs, finishes the training.
# Exit 77 (ctest: skipped) with a clear message only when node/npm/chromium or the npm registry are absent.
# Usage: run_dashboard_test.sh PVM_EXE SOURCE_DIR BINARY_DIR
set -uo pipefail
pvm=$1 src=$2 bin=$3
work="$bin/browser-test"
mkdir -p "$work"
skip() { echo "SKIPPED: $*"; exit 77; }
command -v node >/dev/null || skip "node is not installed (apt-get install nodejs npm)"
command -v npm >/dev/null || skip "npm is not installed (apt-get install npm)"
chromium=${CHROMIUM:-/usr/bin/chromium}
[[ -x "$chromium" ]] || skip "$chromium is absent (apt-get install chromium, see scripts/install-deps.sh)"
if [[ ! -f "$work/node_modules/playwright-core/package.json" ]]; then
  # Debian 12's node is 18: the newest playwright-core for it is 1.57; node >= 20 takes the latest 1.x.
  node_major=$(node -p 'process.versions.node.split(".")[0]')
  pw="playwright-core@1"
  ((node_major < 20)) && pw="playwright-core@1.57"
  echo "installing $pw into $work (npm)"
  # No browser download: playwright-core drives Debian's chromium.
  PLAYWRIGHT_SKIP_BROWSER_DOWNLOAD=1 npm install --prefix "$work" --no-audit --no-fund --loglevel=error \
    "$pw" >"$work/npm.log" 2>&1 || { cat "$work/npm.log"; skip "npm could not install $pw (offline?)"; }
fi

# Frames for the run: a small generated clip (ffmpeg is a build dependency), else a sample video.
frames="$work/frames"
if [[ ! -f "$frames/f0029.png" ]]; then
  mkdir -p "$frames"
  ffmpeg -loglevel error -y -f lavfi -i testsrc=size=64x48:rate=10 -frames:v 30 "$frames/f%04d.png" || {
    echo "FAIL: ffmpeg could not make test frames"; exit 1; }
fi

out="$work/run"
rm -rf "$out"
mkdir -p "$out"
"$pvm" train --model "$src/model_zoo/tiny.json" --data "$frames" --steps 2000000000 --threads 1 --no-progress \
  --log-every 1000000 --snapshot-every 1000000000 --out "$out" --dashboard 0 >"$out/log.txt" 2>&1 &
pid=$!
trap 'kill $pid 2>/dev/null; wait $pid 2>/dev/null' EXIT
url=""
for _ in $(seq 1 300); do
  url=$(grep -o 'http://127\.0\.0\.1:[0-9]*/' "$out/log.txt" | head -1)
  [[ -n "$url" ]] && break
  kill -0 $pid 2>/dev/null || break
  sleep 0.1
done
[[ -n "$url" ]] || { echo "FAIL: the dashboard did not start:"; cat "$out/log.txt"; exit 1; }
echo "dashboard at $url"
PW_PREFIX="$work" CHROMIUM="$chromium" timeout 120 node "$src/tests/browser/dashboard_test.cjs" "$url" "$bin/dashboard_screenshot.png"
rc=$?
# End the run through the dashboard's own command route.
curl_ok=0
if command -v curl >/dev/null; then curl -s -X POST --data finish "${url}api/command" >/dev/null && curl_ok=1; fi
if [[ $curl_ok == 1 ]]; then
  for _ in $(seq 1 100); do kill -0 $pid 2>/dev/null || break; sleep 0.1; done
fi
exit $rc
