#!/bin/sh
# RayFront as other projects use it: the ten-line docs/example/example.c
# rendering a generated volume to a PNG, built
#   intree      by this tree (the public dependency, EXAMPLE given),
#   install     against a `meson install` into a scratch DESTDIR, through
#               pkg-config (also checks the tools and headers are installed),
#   subproject  by a fresh Meson project holding RayFront in subprojects/.
# usage: packaging.sh SRC_ROOT BUILD_ROOT intree|install|subproject [EXAMPLE]
set -eu
src=$1 build=$2 mode=$3
tmp=$(mktemp -d "${TMPDIR:-/tmp}/rf-pkg-XXXXXX")
trap 'rm -rf "$tmp"' EXIT
"$build/tools/rf-gen" head --size=24 -o "$tmp/head.nrrd"
case $mode in
intree)
  "$4" "$tmp/head.nrrd" "$tmp/out.png" ;;
install)
  meson install -C "$build" --no-rebuild --quiet --destdir "$tmp/dest" >/dev/null
  pc=$(find "$tmp/dest" -name rayfront.pc | head -n 1)
  [ -n "$pc" ] || { echo "rayfront.pc is not installed"; exit 1; }
  prefix=$(sed -n 's/^prefix=//p' "$pc")
  for f in bin/rf-render bin/rf-gen include/rayfront/rayfront.h include/rayfront/rf_shm.h include/rayfront/rf_disk.h; do
    [ -e "$tmp/dest$prefix/$f" ] || { echo "not installed: $prefix/$f"; exit 1; }
  done
  if [ -e "$build/librayfront-dicom.so" ]; then # GDCM's module, loaded on first use
    find "$tmp/dest$prefix" -path '*/rayfront/librayfront-dicom.so' | grep -q . ||
      { echo "not installed: rayfront/librayfront-dicom.so"; exit 1; }
  fi
  export PKG_CONFIG_PATH="$(dirname "$pc")"
  pcx="pkg-config --define-variable=prefix=$tmp/dest$prefix"
  cc -std=c11 -Wall -Wextra -Werror $($pcx --cflags rayfront) "$src/docs/example/example.c" \
    -o "$tmp/example" $($pcx --libs rayfront)
  LD_LIBRARY_PATH="$($pcx --variable=libdir rayfront)" "$tmp/example" "$tmp/head.nrrd" "$tmp/out.png" ;;
subproject)
  mkdir -p "$tmp/proj/subprojects"
  cp "$src/docs/example/meson.build" "$src/docs/example/example.c" "$tmp/proj/"
  ln -s "$src" "$tmp/proj/subprojects/rayfront"
  meson setup "$tmp/proj/build" "$tmp/proj" -Drayfront:mpi=disabled >/dev/null
  ninja -C "$tmp/proj/build" >/dev/null
  "$tmp/proj/build/example" "$tmp/head.nrrd" "$tmp/out.png" ;;
*)
  echo "usage: packaging.sh SRC BUILD intree|install|subproject [EXAMPLE]"; exit 2 ;;
esac
[ "$(od -An -tx1 -N4 "$tmp/out.png" | tr -d ' \n')" = 89504e47 ] || { echo "no PNG written"; exit 1; }
echo "ok: $mode"
