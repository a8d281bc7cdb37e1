#!/usr/bin/env bash
# Installs the Debian 12 packages pvm needs to build and test. Idempotent: does nothing when all are present.
# Usage: scripts/install-deps.sh [--demo]   (--demo also installs opencv-doc, whose sample video the demo trains on)
set -euo pipefail
pkgs=(build-essential cmake pkg-config libopencv-dev libopencv-contrib-dev nlohmann-json3-dev libcli11-dev
      libfmt-dev libxxhash-dev libzip-dev libgtest-dev libgmock-dev libbenchmark-dev ffmpeg)
# Virtual world (src/sim): MuJoCo 2.2.2, rendered headless through OSMesa (or EGL surfaceless).
pkgs+=(libmujoco-dev libosmesa6-dev)
# Console and dashboard (src/serve): cpp-httplib; the dashboard's browser test drives Debian's chromium.
pkgs+=(libcpp-httplib-dev chromium); command -v npm >/dev/null || pkgs+=(nodejs npm)  # npm: playwright-core
if [[ "${1:-}" == "--demo" ]]; then pkgs+=(opencv-doc); fi
missing=()
for p in "${pkgs[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if ((${#missing[@]} == 0)); then exit 0; fi
echo "pvm: installing Debian packages: ${missing[*]}"
if [[ $(id -u) -ne 0 ]]; then SUDO=sudo; else SUDO=; fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -q || echo "pvm: apt-get update failed; trying to install from the current package lists"
$SUDO apt-get install -y -q --no-install-recommends "${missing[@]}"
