#!/usr/bin/env bash
# RayFront quick start: install what is missing, build, then run the demo or
# the test suite. Usage: bash scripts/quickstart.sh demo|test [BUILD_DIR]
set -euo pipefail

cd "$(dirname "$0")/.."
what="${1:-}"
build="${2:-build}"
case "$what" in demo|test) ;; *) echo "usage: bash scripts/quickstart.sh demo|test [BUILD_DIR]" >&2; exit 2 ;; esac

packages=(meson ninja-build pkg-config gcc g++ libc6-dev libzstd-dev libpng-dev zlib1g-dev
          libcmocka-dev libjansson-dev libopenmpi-dev openmpi-bin python3-matplotlib
          libmicrohttpd-dev chromium chromium-driver python3-selenium
          libtiff-dev libhdf5-dev libblosc-dev)
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ "${#missing[@]}" -gt 0 ]; then
  echo "quickstart: installing ${missing[*]}"
  SUDO=""; [ "$(id -u)" -eq 0 ] || SUDO="sudo"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi

# OpenMPI refuses to run as root without these; the MPI tests need them.
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1

if [ ! -f "$build/build.ninja" ]; then
  meson setup "$build" --buildtype=release -Dwerror=true
fi
ninja -C "$build"

if [ "$what" = test ]; then
  exec meson test -C "$build" --print-errorlogs --num-processes 2
fi

out=out
mkdir -p "$out"
"$build/tools/rf-gen" head --size=128 --cell=16 -o "$out/head.rfb"
"$build/tools/rf-render" --provider=disk --volume="$out/head.rfb" --tf=head --shading \
  --size=256 --frames=30 --rotate=1 --azimuth=20 --elevation=15 --cache=64 \
  --output="$out/frame-%03d.png" --stats="$out/stats.json"
echo "quickstart: 30 frames in $out/frame-000.png .. $out/frame-029.png, stats in $out/stats.json"
