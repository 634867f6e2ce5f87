#!/bin/sh
# The out-of-core benchmark: stream the head data set into a
# SIZE^3 store, render it from disk with a cache of PCT % of its cells, then
# the same render with the shm provider, and print the figures and the
# disk/shm time ratio. Not a test: it reports, it never fails on a timing.
#   disk_bench.sh DISK_BENCH_EXE [SIZE=1024] [PCT=1] [SHM_SIZE=SIZE]
# RF_BENCH_DIR (default /tmp/rf-bench) holds the store between runs.
set -eu
exe=$1
size=${2:-${RF_BENCH_SIZE:-1024}}
pct=${3:-${RF_BENCH_PCT:-1}}
shm_size=${4:-${RF_BENCH_SHM_SIZE:-$size}}
cell=${RF_BENCH_CELL:-32}
workers=${RF_BENCH_WORKERS:-2}
io=${RF_BENCH_IO:-2}
img=${RF_BENCH_IMG:-512}
frames=${RF_BENCH_FRAMES:-2}
dir=${RF_BENCH_DIR:-/tmp/rf-bench}
mkdir -p "$dir"
store="$dir/head-$size-c$cell.rfb"
[ -f "$store" ] || "$exe" make "$store" --size="$size" --cell="$cell"
common="--cell=$cell --cache-pct=$pct --workers=$workers --io=$io --img=$img --frames=$frames"
disk=$("$exe" render disk "$store" --size="$size" $common --drop-cache)
echo "$disk"
shm=$("$exe" render shm --size="$shm_size" $common)
echo "$shm"
get() { echo "$1" | tr ' ' '\n' | sed -n "s/^$2=//p"; }
echo "disk/shm wall ratio at ${size}^3 vs ${shm_size}^3: $(echo "$(get "$disk" wall_s) $(get "$shm" wall_s)" | awk '{printf "%.2f", $1 / $2}')"
