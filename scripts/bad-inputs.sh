#!/usr/bin/env bash
# Print the table of docs/reliability.md: every bad input below is made in a
# scratch directory and given to the real tools; each row is the input, the
# command, its exit status and the line the user sees on stderr.
# Usage: bash scripts/bad-inputs.sh BUILD_DIR > table.md
set -uo pipefail

build="$(cd "${1:?usage: bash scripts/bad-inputs.sh BUILD_DIR}" && pwd)"
render="$build/tools/rf-render" brick="$build/tools/rf-brick" gen="$build/tools/rf-gen"
d=$(mktemp -d)
trap 'rm -rf "$d"' EXIT
cd "$d" || exit 1

row() { # WHAT COMMAND...
  local what="$1" out rc
  shift
  "$@" >/dev/null 2>err.txt
  rc=$?
  out=$(head -n 1 err.txt)
  out=${out//$d\//}
  out=${out//|/\\|}
  local cmd="$*"
  cmd=${cmd//$build\/tools\//}
  cmd=${cmd//$d\//}
  cmd=${cmd//|/\\|}
  cmd=${cmd//$'\n'/\\n}
  printf '| %s | `%s` | %s | %s |\n' "$what" "$cmd" "$rc" "${out:-(nothing)}"
}

nrrd() { # FILE HEADER-LINES... (a 3x2x2 payload follows)
  local f="$1"
  shift
  { printf 'NRRD0004\n'; printf '%s\n' "$@"; printf '\n'; printf 'abcdefghijkl'; } > "$f"
}

R() { row "$1" "$render" --volume="$2" --size=16 --quiet --output=o.png "${@:3}"; }

"$gen" head --size=16 -o good.nrrd
"$gen" head --size=16 --cell=8 -o good.rfb

echo '| bad input | command | exit | what the user sees (stderr) |'
echo '|---|---|---|---|'
# --- volume files ---
R "missing file" absent.nrrd
mkdir adir && R "a directory" adir
: > empty.nrrd && R "empty file" empty.nrrd
printf 'hello world' > junk.dat && R "raw file without --dims/--dtype" junk.dat
R "raw file shorter than --dims say" junk.dat --dims=4,4,4 --dtype=uint8
head -c 150 good.nrrd > trunc.nrrd && R "NRRD cut inside the data" trunc.nrrd
head -c 40 good.nrrd > trunchdr.nrrd && R "NRRD cut inside the header" trunchdr.nrrd
nrrd dim2.nrrd "type: uint8" "dimension: 2" "sizes: 3 4" "encoding: raw" && R "NRRD, 2-D" dim2.nrrd
nrrd type.nrrd "type: double" "dimension: 3" "sizes: 3 2 2" "encoding: raw" && R "NRRD, type double" type.nrrd
nrrd enc.nrrd "type: uint8" "dimension: 3" "sizes: 3 2 2" "encoding: bzip2" && R "NRRD, bzip2 encoding" enc.nrrd
nrrd ovf.nrrd "type: uint8" "dimension: 3" "sizes: 99999999999999999999 1 1" "encoding: raw" && R "NRRD, size overflows" ovf.nrrd
nrrd huge.nrrd "type: float" "dimension: 3" "sizes: 100000 100000 100000" "endian: little" "encoding: raw" && R "NRRD, 4 PB promised, 12 bytes present" huge.nrrd
nrrd nan.nrrd "type: uint8" "dimension: 3" "sizes: 3 2 2" "spacings: 1 nan 1" "encoding: raw" && R "NRRD, spacing NaN" nan.nrrd
nrrd neg.nrrd "type: uint8" "dimension: 3" "sizes: 3 2 2" "spacings: 1 1 -2" "encoding: raw" && R "NRRD, negative spacing" neg.nrrd
nrrd zero.nrrd "type: uint8" "dimension: 3" "sizes: 3 0 2" "encoding: raw" && R "NRRD, size 0" zero.nrrd
nrrd noend.nrrd "type: uint16" "dimension: 3" "sizes: 3 2 2" "encoding: raw" && R "NRRD, 16-bit without endian" noend.nrrd
nrrd twice.nrrd "type: uint8" "dimension: 3" "sizes: 3 2 2" "sizes: 3 2 2" "encoding: raw" && R "NRRD, field given twice" twice.nrrd
nrrd notype.nrrd "dimension: 3" "sizes: 3 2 2" "encoding: raw" && R "NRRD, no type" notype.nrrd
nrrd obl.nrrd "type: uint8" "dimension: 3" "sizes: 3 2 2" "space directions: (1,1,0) (0,1,0) (0,0,1)" "encoding: raw" && R "NRRD, oblique axes" obl.nrrd
nrrd gz.nrrd "type: uint8" "dimension: 3" "sizes: 3 2 2" "encoding: gzip" && R "NRRD, gzip data not gzip" gz.nrrd
{ printf 'NRRD0004\ntype: uint8\ndimension: 3\nsizes: 3 2 2\nencoding: raw\ndata file: absent.raw\n\n'; } > det.nhdr && R "detached header, data file missing" det.nhdr
{ printf 'NRRD0004\ntype: uint8\ndimension: 3\nsizes: 3 2 2\nencoding: raw\ndata file: LIST\n\n'; } > list.nhdr && R "detached header, data file LIST" list.nhdr
{ printf 'NRRD0004\n'; head -c 5000 /dev/zero | tr '\0' 'x'; printf '\n\n'; } > long.nrrd && R "NRRD, 5000-byte header line" long.nrrd
{ printf 'NRRD0004\ntype: uint8\n'; printf 'a\0b\n'; } > nul.nrrd && R "NRRD, NUL byte in header" nul.nrrd
# --- NIfTI-1 and MetaImage (headers made with python3) ---
nii() { # FILE SIZEOF DIM0 DTYPE BITPIX VOXOFF MAGIC PAYLOAD-BYTES
  python3 -c '
import struct, sys
f, so, d0, dt, bp, vo, mg, n = sys.argv[1:]
h = bytearray(348)
struct.pack_into("<i", h, 0, int(so))
struct.pack_into("<8h", h, 40, int(d0), 2, 2, 2, 1, 1, 1, 1)
struct.pack_into("<2h", h, 70, int(dt), int(bp))
struct.pack_into("<4f", h, 76, 1, 1, 1, 1)
struct.pack_into("<f", h, 108, float(vo))
h[344:348] = mg.encode().ljust(4, b"\0")[:4]
open(f, "wb").write(bytes(h) + bytes(4) + bytes(int(n)))' "$@"
}
if command -v python3 >/dev/null; then
  : > empty.nii && R "NIfTI, empty file" empty.nii
  nii badsize.nii 999 3 2 8 352 n+1 8 && R "NIfTI, sizeof_hdr 999" badsize.nii
  nii magic.nii 348 3 2 8 352 xyz 8 && R "NIfTI, bad magic" magic.nii
  nii cplx.nii 348 3 32 64 352 n+1 64 && R "NIfTI, complex voxels" cplx.nii
  nii dim0.nii 348 0 2 8 352 n+1 8 && R "NIfTI, dim[0] = 0" dim0.nii
  nii short.nii 348 3 2 8 352 n+1 3 && R "NIfTI, data cut short" short.nii
  nii off.nii 348 3 2 8 99999 n+1 8 && R "NIfTI, vox_offset past the end" off.nii
  nii pair.nii 348 3 2 8 0 ni1 0 && R "NIfTI, ni1 (pair) magic in a .nii" pair.nii
fi
printf 'ObjectType = Image\nNDims = 3\nElementType = MET_UCHAR\nElementDataFile = LOCAL\n' > nodim.mha && R "MetaImage, no DimSize" nodim.mha
printf 'ObjectType = Image\nNDims = 3\nDimSize = 2 2 2\nElementType = MET_LONG_LONG\nElementDataFile = LOCAL\n' > type.mha && R "MetaImage, 64-bit integers" type.mha
printf 'ObjectType = Image\nNDims = 3\nDimSize = 2 2 2\nElementType = MET_UCHAR\nElementDataFile = LOCAL\nabc' > short.mha && R "MetaImage, data cut short" short.mha
printf 'ObjectType = Image\nNDims = 3\nDimSize = 2 2 2\nElementType = MET_UCHAR\nElementDataFile = absent.raw\n' > det.mhd && R "MetaImage, data file missing" det.mhd
printf 'ObjectType = Image\nNDims = 4\nDimSize = 2 2 2 2\nElementType = MET_UCHAR\nElementDataFile = LOCAL\n' > nd4.mha && R "MetaImage, 4-D" nd4.mha
printf 'ObjectType = Image\nNDims = 3\nDimSize = 2 2 2\nElementType = MET_UCHAR\nCompressedData = True\nElementDataFile = LOCAL\nnot zlib' > z.mha && R "MetaImage, compressed data not zlib" z.mha
# --- brick stores ---
row "missing store" "$brick" verify absent.rfb
: > empty.rfb && row "empty store" "$brick" verify empty.rfb
cp good.nrrd magic.rfb && row "not a store (an NRRD named .rfb)" "$brick" verify magic.rfb
head -c 1000 good.rfb > trunc.rfb && row "store cut short" "$brick" verify trunc.rfb
cp good.rfb ver.rfb && printf '\x09' | dd of=ver.rfb bs=1 seek=8 conv=notrunc 2>/dev/null && row "store, future format version" "$brick" verify ver.rfb
cp good.rfb hdr.rfb && printf '\xff' | dd of=hdr.rfb bs=1 seek=60 conv=notrunc 2>/dev/null && row "store, one header byte flipped" "$brick" info hdr.rfb
cp good.rfb idx.rfb && printf '\xff' | dd of=idx.rfb bs=1 seek=200 conv=notrunc 2>/dev/null && row "store, one index byte flipped" "$brick" info idx.rfb
size=$(stat -c %s good.rfb)
cp good.rfb cell.rfb && printf '\xff' | dd of=cell.rfb bs=1 seek=$((size - 20)) conv=notrunc 2>/dev/null
row "store, one cell byte flipped: verify" "$brick" verify cell.rfb
row "store, one cell byte flipped: render" "$render" --provider=disk --volume=cell.rfb --size=16 --quiet --output=o.png --tf=ramp:0,1,1
R "store, one cell byte flipped: read as a volume (shm)" cell.rfb
cp good.rfb long.rfb && printf 'tail' >> long.rfb && row "store with bytes appended" "$brick" verify long.rfb
row "--cell differs from the store's" "$render" --provider=disk --volume=good.rfb --cell=16 --size=16 --quiet
# --- transfer functions ---
R "ramp with A > B" good.nrrd --tf=ramp:0.9,0.1,1
R "unknown preset" good.nrrd --tf=skull
R "missing TF file" good.nrrd --tf=absent.json
printf '{"points": [[0, 0, 0, 0, 0], ' > bad.json && R "TF JSON cut short" good.nrrd --tf=bad.json
printf '{"points": [[0.5, 0, 0, 0, 0], [0.2, 1, 1, 1, 1]]}' > order.json && R "TF JSON, points not increasing" good.nrrd --tf=order.json
printf '{"points": [[0, 0, 0, 0, 2]]}' > range.json && R "TF JSON, alpha 2" good.nrrd --tf=range.json
printf '{"points": [[0, 0, 0, 0, 0]], "colour": 1}' > key.json && R "TF JSON, unknown key" good.nrrd --tf=key.json
printf '{"points": [[0, 0, 0, 0, 0]], "points": [[1, 1, 1, 1, 1]]}' > dup.json && R "TF JSON, duplicate key" good.nrrd --tf=dup.json
# --- command lines ---
row "unknown option" "$render" --volme=good.nrrd
row "number out of range" "$render" --volume=good.nrrd --cell=1
row "NaN" "$render" --volume=good.nrrd --zoom=nan
row "trailing garbage" "$render" --volume=good.nrrd --workers=4x
row "missing value" "$render" --volume
row "output pattern for several frames" "$render" --volume=good.nrrd --frames=3 --output=a.png
row "dangerous output pattern" "$render" --volume=good.nrrd --frames=3 --output=a%s%n.png
row "rf-gen unknown data set" "$gen" skull -o x.nrrd
row "rf-gen bad size" "$gen" head --size=0 -o x.nrrd
row "rf-brick build, no -o" "$brick" build good.nrrd
row "rf-brick build, bad --cell" "$brick" build good.nrrd -o x.rfb --cell=1
# --- outputs ---
R "output into a missing directory" good.nrrd --output=no/such/dir/o.png
R "output is a directory" good.nrrd --output=adir
R "stats into a missing directory" good.nrrd --stats=no/such/s.json
row "store into a missing directory" "$brick" build good.nrrd -o no/such/x.rfb
row "rf-gen into a missing directory" "$gen" head --size=8 -o no/such/x.nrrd
# --- FIFOs: refused at once, never waited on ---
mkfifo fifo.nrrd fifo.rfb fdata.raw mdata.raw pair.img
R "volume is a FIFO" fifo.nrrd
row "store is a FIFO (disk provider)" "$render" --provider=disk --volume=fifo.rfb --size=16 --quiet
row "store is a FIFO (rf-brick verify)" "$brick" verify fifo.rfb
row "input is a FIFO (rf-brick build)" "$brick" build fifo.nrrd -o x.rfb
{ printf 'NRRD0004\ntype: uint8\ndimension: 3\nsizes: 2 2 2\nencoding: raw\ndata file: fdata.raw\n\n'; } > fifo.nhdr && R "detached NRRD data file is a FIFO" fifo.nhdr
printf 'NDims = 3\nDimSize = 2 2 2\nElementType = MET_UCHAR\nElementDataFile = mdata.raw\n' > fifo.mhd && R "MetaImage ElementDataFile is a FIFO" fifo.mhd
python3 -c '
import struct
h = bytearray(348)
struct.pack_into("<i", h, 0, 348)
struct.pack_into("<8h", h, 40, 3, 2, 2, 2, 1, 1, 1, 1)
struct.pack_into("<2h", h, 70, 2, 8)
struct.pack_into("<4f", h, 76, 1, 1, 1, 1)
h[344:348] = b"ni1\0"
open("pair.hdr", "wb").write(bytes(h))' && R "NIfTI .img is a FIFO" pair.hdr
# --- compressed data past the voxels: refused after one byte, not inflated ---
python3 -c '
import zlib
z = zlib.compressobj(1, zlib.DEFLATED, 31)
body = z.compress(bytes(range(1, 9)))
for _ in range(64): body += z.compress(bytes(1 << 20))
body += z.flush()
open("bomb.nrrd", "wb").write(b"NRRD0004\ntype: uint8\ndimension: 3\nsizes: 2 2 2\nencoding: gzip\n\n" + body)' &&
  R "gzip NRRD: 8 voxel bytes, then 64 MiB of zeros in the member" bomb.nrrd
# --- spacing and field-of-view limits ---
R "fov below 0.001 degree" good.nrrd --projection=perspective --fov=1e-6
R "fov 1e-300" good.nrrd --projection=perspective --fov=1e-300
printf 'abcdefghijkl' > sp.raw && R "raw spacing 1e-300" sp.raw --dims=3,2,2 --dtype=uint8 --spacing=1e-300,1,1
nrrd tiny.nrrd "type: uint8" "dimension: 3" "sizes: 3 2 2" "spacings: 1e-300 1 1" "encoding: raw" && R "NRRD, spacing 1e-300" tiny.nrrd
nrrd tinydir.nrrd "type: uint8" "dimension: 3" "sizes: 3 2 2" "space: right-anterior-superior" "space directions: (1e-200,0,0) (0,1,0) (0,0,1)" "encoding: raw" && R "NRRD, space direction of length 1e-200" tinydir.nrrd
# --- a store whose ghost voxel disagrees with its neighbour (valid checksums) ---
python3 - <<'PY' && row "store, a ghost differs from the neighbour's voxel" "$brick" verify ghost.rfb
import ctypes, struct, zlib
zs = ctypes.CDLL("libzstd.so.1")
zs.ZSTD_compressBound.restype = ctypes.c_size_t
zs.ZSTD_compress.restype = ctypes.c_size_t
zs.ZSTD_decompress.restype = ctypes.c_size_t
zs.ZSTD_compress.argtypes = [ctypes.c_char_p, ctypes.c_size_t, ctypes.c_char_p, ctypes.c_size_t, ctypes.c_int]
zs.ZSTD_decompress.argtypes = [ctypes.c_char_p, ctypes.c_size_t, ctypes.c_char_p, ctypes.c_size_t]
b = bytearray(open("good.rfb", "rb").read())
n = struct.unpack_from("<Q", b, 96)[0]
ix = 128
ents = [list(struct.unpack_from("<QQQffII", b, ix + 40 * c)) for c in range(n)]
k = 1  # cell 1: its x-ghost at box x = 1 repeats a voxel of cell 0
off, cs, rs, lo, hi, crc, fl = ents[k]
raw = ctypes.create_string_buffer(rs)
zs.ZSTD_decompress(raw, rs, bytes(b[off:off + cs]), cs)
cell = bytearray(raw.raw)
D = 12
at = 1 + D * (4 + D * 4)
cell[at] = cell[at] ^ 1
frame = ctypes.create_string_buffer(zs.ZSTD_compressBound(rs))
fn = zs.ZSTD_compress(frame, len(frame), bytes(cell), rs, 3)
vals = list(cell)
ents[k][1], ents[k][3], ents[k][4], ents[k][5] = fn, float(min(vals)), float(max(vals)), zlib.crc32(frame.raw[:fn])
data, pos = bytearray(), ix + 40 * n + 4
for c in range(n):
    src = frame.raw[:fn] if c == k else bytes(b[ents[c][0]:ents[c][0] + ents[c][1]])
    ents[c][0] = pos + len(data)
    data += src
index = b"".join(struct.pack("<QQQffII", *e) for e in ents)
index += struct.pack("<I", zlib.crc32(index))
head = bytearray(b[:128])
struct.pack_into("<Q", head, 112, 128 + len(index) + len(data))
struct.pack_into("<I", head, 124, zlib.crc32(bytes(head[:124])))
open("ghost.rfb", "wb").write(bytes(head) + index + bytes(data))
PY
# --- MPI ranks that disagree (when mpirun is there) ---
if command -v mpirun >/dev/null; then
  export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
  mkdir -p ra rb && "$gen" head --size=16 -o ra/v.nrrd >/dev/null && "$gen" spheres --size=16 -o rb/v.nrrd >/dev/null
  M=("$render" --provider=mpi --volume=v.nrrd --size=16 --quiet --output="$d/o.png")
  row "MPI: another file of the same size on rank 1" mpirun --quiet --oversubscribe -np 1 --wdir "$d/ra" "${M[@]}" : -np 1 --wdir "$d/rb" "${M[@]}"
  row "MPI: --frames differs on rank 1" mpirun --quiet --oversubscribe -np 1 --wdir "$d/ra" "${M[@]}" : -np 1 --wdir "$d/ra" "${M[@]}" --frames=3 --output="$d/f%d.png"
  row "MPI: rank 1 on --provider=shm" mpirun --quiet --oversubscribe -np 1 --wdir "$d/ra" "${M[@]}" : -np 1 --wdir "$d/ra" "${M[@]}" --provider=shm
fi
# --- outputs that would destroy something (nodes made here, never the system's) ---
R "output is the input volume" good.nrrd --output=good.nrrd
R "stats is the input volume" good.nrrd --stats=good.nrrd
R "stats is the output" good.nrrd --output=same.png --stats=same.png
ln -s good.nrrd alias.png && R "output is a symlink to the input" good.nrrd --output=alias.png
ln good.nrrd f-1.png && R "one frame of a pattern is the input (a hard link)" good.nrrd --frames=3 --output=f-%d.png
row "store built over its input" "$brick" build good.nrrd -o good.nrrd
mknod blk b 7 200 && R "output is a block device" good.nrrd --output=blk
row "store onto a block device" "$brick" build good.nrrd -o blk
row "rf-gen onto a block device" "$gen" head --size=8 -o blk
mkfifo fifo && R "output is a FIFO nobody reads" good.nrrd --output=fifo
echo OLD > k-000.png && mkdir k-002.png && R "a frame path is a directory (k-000.png is kept)" good.nrrd --frames=3 --output=k-%03d.png
R "frames into a directory that does not exist, checked first" good.nrrd --frames=200 --output=nodir/f-%03d.png
R "memory limit too small" good.nrrd --size=512 --memory=1M
# --- messages ---
R "newline in a file name" $'a\nrf-render: forged.nrrd'
row "rank variable without mpirun" env OMPI_COMM_WORLD_RANK=1 "$render" --volme=good.nrrd
R "step too small for the volume" good.nrrd --step=1e-9
R "opacity threshold that is 0 as a float" good.nrrd --opacity-threshold=1e-300
R "too many I/O threads" good.nrrd --io-threads=256
R "wave images with a baseline" good.nrrd --traversal=scanline --wave=w%d.png
row "memory size without a number" "$render" --volume=good.nrrd --memory=G
