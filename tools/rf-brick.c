/* rf-brick: build, describe and check brick stores (.rfb).
 *
 *   rf-brick build INPUT -o OUT.rfb [--cell=N] [--levels=auto|N] [--zstd-level=L]
 *                  [--threads=T] [--level=N (the input's resolution level)]
 *                  [--dims=X,Y,Z --dtype=T --spacing=SX,SY,SZ]   (raw input)
 *   rf-brick info STORE
 *   rf-brick verify STORE
 *
 * "level" is always a resolution level (0 = full resolution); the zstd
 * compression level is --zstd-level. The old spellings (--input-level, and
 * --level meaning zstd) are refused with a line naming the new one.
 *
 * The input is read slab by slab through rf_volume_slabs (the readers own
 * the formats) and fed to the streaming writer a slab at a time (at most
 * SLAB_BYTES, at least a plane), so memory is one slab, the reader's own
 * buffer (a z-row of chunks, say) and the writer's few layers of planes (per
 * level: the coarser levels cascade from level 0's planes). The writer
 * copies each plane into its buffers on arrival, so a thin slab costs
 * nothing but calls. Errors are one line on stderr;
 * exit 0 on success, 1 on failure, 2 on a usage error. verify exits 0 only
 * if every checksum of the store holds.
 */
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "levels.h"
#include "paths.h"
#include "rayfront/output.h"
#include "rayfront/store.h"

#define USAGE                                                                           \
  "usage: rf-brick build INPUT -o OUT.rfb [--cell=N] [--levels=auto|N] [--zstd-level=L]\n" \
  "                      [--threads=T] [--dims=X,Y,Z --dtype=TYPE --spacing=SX,SY,SZ]\n" \
  "                      [--level=N (the input's resolution level: OME-Zarr, store)]\n" \
  "                      [--channel=N --time=N (OME-Zarr axes c and t, 0)]\n"           \
  "                      [--series=UID (DICOM directory with several series)]\n"        \
  "       rf-brick info STORE\n"                                                        \
  "       rf-brick verify STORE\n"

static int usage_error(const char *fmt, const char *arg) {
  char line[2048];
  snprintf(line, sizeof line, fmt, arg);
  rf_tool_print(stderr, "rf-brick", line);
  fprintf(stderr, "%s", USAGE);
  return 2;
}

static int fail_line(const char *line) {
  rf_tool_print(stderr, "rf-brick", line);
  return 1;
}

static int parse_int(const char *s, long lo, long hi, int *out) {
  char *end;
  errno = 0;
  long v = strtol(s, &end, 10);
  if (errno || end == s || *end || v < lo || v > hi) return -1;
  *out = (int)v;
  return 0;
}

/* "A,B,C" into three numbers; integers if ints is set. */
static int parse_triple(const char *s, int ints, double out[3]) {
  char *end;
  for (int a = 0; a < 3; a++) {
    errno = 0;
    out[a] = strtod(s, &end);
    if (errno || end == s || (a < 2 ? *end != ',' : *end != 0)) return -1;
    if (!(out[a] > 0) || out[a] > 1e15 || (ints && out[a] != (double)(int64_t)out[a])) return -1;
    s = end + 1;
  }
  return 0;
}

typedef struct build_args {
  const char *input, *output;
  rf_store_writer_settings ws;
  rf_read_hints hints;
  int level_given;
} build_args;

static int parse_hint(build_args *b, const char *arg) {
  double t[3];
  if (!strncmp(arg, "--dims=", 7)) {
    if (parse_triple(arg + 7, 1, t)) return usage_error("bad --dims '%s'", arg + 7);
    b->hints.have_dims = 1;
    for (int a = 0; a < 3; a++) b->hints.dims[a] = (int64_t)t[a];
  } else if (!strncmp(arg, "--spacing=", 10)) {
    if (parse_triple(arg + 10, 0, t)) return usage_error("bad --spacing '%s'", arg + 10);
    b->hints.have_spacing = 1;
    for (int a = 0; a < 3; a++) b->hints.spacing[a] = t[a];
  } else if (!strncmp(arg, "--input-level", 13)) {
    return usage_error("%s: the input's resolution level is now --level=N", "--input-level");
  } else if (!strncmp(arg, "--level=", 8)) {
    int l;
    if (parse_int(arg + 8, 0, RF_STORE_MAX_LEVELS - 1, &l))
      return usage_error("bad --level '%s': the input's resolution level, 0..31 (the zstd level "
                         "is --zstd-level)", arg + 8);
    b->hints.level = (int32_t)l;
    b->level_given = 1;
  } else if (!strncmp(arg, "--channel=", 10) || !strncmp(arg, "--time=", 7)) {
    /* OME-Zarr axes c and t */
    int ch = arg[2] == 'c';
    const char *v = arg + (ch ? 10 : 7);
    char *end;
    long l = strtol(v, &end, 10);
    if (end == v || *end || l < 0 || l > 2147483647L)
      return usage_error(ch ? "bad --channel '%s'" : "bad --time '%s'", v);
    if (ch) b->hints.channel = (int32_t)l;
    else b->hints.time = (int32_t)l;
  } else if (!strncmp(arg, "--series=", 9)) {
    if (!arg[9] || strlen(arg + 9) > 64) return usage_error("bad --series '%s' (a DICOM UID)", arg + 9);
    b->hints.series = arg + 9;
  } else if (!strncmp(arg, "--dtype=", 8)) {
    if (rf_dtype_parse(arg + 8, &b->hints.dtype) != RF_OK)
      return usage_error("unknown --dtype '%s'", arg + 8);
    b->hints.have_dtype = 1;
  } else {
    return usage_error("unknown option '%s'", arg);
  }
  return 0;
}

static int parse_build_arg(build_args *b, int argc, char **argv, int *i) {
  const char *arg = argv[*i];
  if (!strcmp(arg, "-o")) {
    if (++*i >= argc) return usage_error("%s needs a file name", "-o");
    b->output = argv[*i];
  } else if (!strncmp(arg, "--output=", 9)) {
    b->output = arg + 9;
  } else if (!strncmp(arg, "--cell=", 7)) {
    if (parse_int(arg + 7, 2, 1024, &b->ws.cell)) return usage_error("bad --cell '%s' (2..1024)", arg + 7);
  } else if (!strncmp(arg, "--zstd-level=", 13)) {
    if (parse_int(arg + 13, -131072, 22, &b->ws.zstd_level))
      return usage_error("bad --zstd-level '%s'", arg + 13);
  } else if (!strncmp(arg, "--levels=", 9)) {
    if (!strcmp(arg + 9, "auto")) b->ws.levels = RF_STORE_LEVELS_AUTO;
    else if (parse_int(arg + 9, 1, RF_STORE_MAX_LEVELS, &b->ws.levels))
      return usage_error("bad --levels '%s': want auto or 1..32, level 0 included", arg + 9);
  } else if (!strncmp(arg, "--threads=", 10)) {
    if (parse_int(arg + 10, 0, 256, &b->ws.threads)) return usage_error("bad --threads '%s' (0..256)", arg + 10);
  } else if (arg[0] == '-' && arg[1]) {
    return parse_hint(b, arg);
  } else if (!b->input) {
    b->input = arg;
  } else {
    return usage_error("unexpected argument '%s'", arg);
  }
  return 0;
}

/* Bytes per read, and planes at most: 32 planes of a small volume, one to
 * a few planes of a large one (4 of 2048^2 uint8). */
#define SLAB_BYTES ((size_t)16 << 20)
#define SLAB_PLANES 32

/* Planes per read for planes of plane bytes. */
static int64_t slab_planes(size_t plane) {
  size_t n = plane ? SLAB_BYTES / plane : SLAB_PLANES;
  return n < 1 ? 1 : n > SLAB_PLANES ? SLAB_PLANES : (int64_t)n;
}

/* Stream the input into the writer; the store appears only when complete. */
static rf_status build_store(const build_args *b, char *err, size_t errlen) {
  rf_volume_slabs *in = NULL;
  rf_store_writer *w = NULL;
  void *buf = NULL;
  rf_status st = rf_volume_slabs_open(b->input, &b->hints, &in, err, errlen);
  if (st != RF_OK) goto done;
  const rf_volume_info *info = rf_volume_slabs_info(in);
  size_t plane = (size_t)info->dims[0] * (size_t)info->dims[1] * rf_dtype_size(info->dtype);
  if ((st = rf_store_writer_open(&w, b->output, info, &b->ws, err, errlen)) != RF_OK) goto done;
  int64_t slab = slab_planes(plane);
  if (!(buf = malloc(plane * (size_t)slab))) {
    snprintf(err, errlen, "%s: out of memory for a slab", b->input);
    st = RF_ENOMEM;
    goto done;
  }
  for (int64_t z = 0; z < info->dims[2]; z += slab) {
    int64_t nz = info->dims[2] - z < slab ? info->dims[2] - z : slab;
    if ((st = rf_volume_slabs_read(in, nz, buf, err, errlen)) != RF_OK) goto done;
    if ((st = rf_store_writer_put(w, buf, nz, err, errlen)) != RF_OK) goto done;
  }
  st = rf_store_writer_finish(w, err, errlen);
done:
  free(buf);
  rf_store_writer_close(&w);
  rf_volume_slabs_close(&in);
  return st;
}

static int cmd_build(int argc, char **argv) {
  build_args b = {0};
  char err[1024] = "";
  rf_store_writer_settings_default(&b.ws);
  rf_read_hints_default(&b.hints);
  for (int i = 2; i < argc; i++) {
    int r = parse_build_arg(&b, argc, argv, &i);
    if (r) return r;
  }
  if (!b.input) return usage_error("%s", "build needs an INPUT volume");
  if (!b.output) return usage_error("%s", "build needs -o OUT.rfb");
  /* Before the input is read: the store must be writable, and not the input. */
  if (rf_output_check(b.output, err, sizeof err) != RF_OK) return fail_line(err);
  if (rf_tool_same_file(b.input, b.output)) {
    snprintf(err, sizeof err, "%s: is the input %s; not written over", b.output, b.input);
    return fail_line(err);
  }
  if (b.level_given && b.hints.level > 0 && rf_tool_input_kind(b.input) == RF_TOOL_INPUT_PLAIN) {
    snprintf(err, sizeof err,
             "--level=%d: %s has one resolution level (only brick stores and OME-Zarr "
             "multiscales have more; the zstd level is --zstd-level)", (int)b.hints.level, b.input);
    return fail_line(err);
  }
  rf_tool_cleanup_on_signals(NULL); /* Ctrl-C leaves no temporary */
  rf_status st = build_store(&b, err, sizeof err);
  if (st != RF_OK) return fail_line(err[0] ? err : rf_strerror(st));
  return 0;
}

static int open_store(const char *path, int level, rf_store **d) {
  char err[1024] = "";
  rf_status st = rf_store_open_level(d, path, level, NULL, err, sizeof err);
  if (st == RF_OK) return 0;
  return fail_line(err[0] ? err : rf_strerror(st));
}

static void print_info(const char *path, const rf_store *d, const rf_store_info *in) {
  const rf_volume_info *v = &in->volume;
  double ratio = in->compressed_bytes ? (double)in->raw_bytes / (double)in->compressed_bytes : 0;
  printf("store:       %s (format version %d)\n", path, in->version);
  printf("volume:      %lld x %lld x %lld %s, spacing %g x %g x %g\n", (long long)v->dims[0],
         (long long)v->dims[1], (long long)v->dims[2], rf_dtype_name(v->dtype), v->spacing[0],
         v->spacing[1], v->spacing[2]);
  printf("cells:       %lld (%d x %d x %d) of edge %d, %d ghost voxels, zstd level %d\n",
         (long long)in->cells_total, in->ncells[0], in->ncells[1], in->ncells[2], in->cell,
         in->ghost, in->zstd_level);
  printf("size:        %llu bytes on disk, %llu compressed, %llu raw (ratio %.2f)\n",
         (unsigned long long)in->file_bytes, (unsigned long long)in->compressed_bytes,
         (unsigned long long)in->raw_bytes, ratio);
  printf("largest:     %llu bytes (one frame)\n", (unsigned long long)in->max_frame_bytes);
  printf("empty cells: %lld all zero, %lld constant (of %lld)\n", (long long)in->zero_cells,
         (long long)in->constant_cells, (long long)in->cells_total);
  printf("values:      %g .. %g\n", in->value_lo, in->value_hi);
  printf("levels:      %d (level 0 above; each next one halves every axis, 2x2x2 mean)\n",
         in->levels);
  for (int l = 0; l < in->levels; l++) {
    rf_store_level_info li;
    if (rf_store_get_level_info(d, l, &li) != RF_OK) break;
    printf("  level %-2d   %lld x %lld x %lld, spacing %g x %g x %g, %lld cell%s (%d x %d x %d), "
           "%llu bytes\n", l, (long long)li.dims[0], (long long)li.dims[1], (long long)li.dims[2],
           li.spacing[0], li.spacing[1], li.spacing[2], (long long)li.cells, li.cells == 1 ? "" : "s",
           li.ncells[0],
           li.ncells[1], li.ncells[2], (unsigned long long)li.compressed_bytes);
  }
}

static int cmd_info(int argc, char **argv) {
  rf_store *d = NULL;
  rf_store_info in;
  if (argc != 3) return usage_error("%s", "info takes one STORE");
  if (open_store(argv[2], 0, &d)) return 1;
  rf_store_get_info(d, &in);
  print_info(argv[2], d, &in);
  rf_store_close(&d);
  return 0;
}

static void report_bad(void *user, int64_t cell, rf_status s, const char *line) {
  int level = *(const int *)user;
  (void)cell;
  char buf[1200];
  if (level > 0) snprintf(buf, sizeof buf, "level %d: %s [%s]", level, line, rf_status_name(s));
  else snprintf(buf, sizeof buf, "%s [%s]", line, rf_status_name(s));
  rf_tool_print(stderr, "rf-brick", buf);
}

/* Every level in turn: its frames and its ghosts, and (below level 0) that
 * its voxels are the mean of the level above. */
static int cmd_verify(int argc, char **argv) {
  rf_store *d = NULL, *above = NULL;
  int64_t bad = 0, all_bad = 0, total = 0;
  int above_ok = 0;
  rf_status first = RF_OK;
  if (argc != 3) return usage_error("%s", "verify takes one STORE");
  if (open_store(argv[2], 0, &d)) return 1;
  rf_store_info in;
  rf_store_get_info(d, &in);
  int levels = in.levels;
  for (int l = 0; l < levels; l++) {
    if (l > 0 && open_store(argv[2], l, &d)) {
      rf_store_close(&above);
      return 1;
    }
    rf_status st = rf_store_verify(d, report_bad, &l, &bad, NULL, 0);
    total += rf_store_grid(d)->cells_total;
    all_bad += bad;
    if (st != RF_OK && first == RF_OK) first = st;
    if (st != RF_OK && bad == 0) {
      char line[1200];
      snprintf(line, sizeof line, "%s: level %d: verify failed: %s", argv[2], l, rf_strerror(st));
      rf_tool_print(stderr, "rf-brick", line);
    }
    int sound = st == RF_OK;
    /* Both levels sound: is this one the mean of the level above? */
    if (above && above_ok && sound) {
      st = rf_store_verify_filter(above, d, report_bad, &l, &bad, NULL, 0);
      all_bad += bad;
      if (st != RF_OK && first == RF_OK) first = st;
    }
    above_ok = sound;
    rf_store_close(&above);
    above = d;
    d = NULL;
  }
  rf_store_close(&above);
  if (first == RF_OK)
    printf("%s: header, index and %lld cells in %d level%s: all checksums hold, all ghosts "
           "match%s\n", argv[2], (long long)total, levels, levels == 1 ? "" : "s",
           levels > 1 ? ", every level is the mean of the one above" : "");
  else if (all_bad > 0) {
    char line[1200];
    snprintf(line, sizeof line, "%s: %lld of %lld cells are bad", argv[2], (long long)all_bad,
             (long long)total);
    rf_tool_print(stderr, "rf-brick", line);
  }
  return first == RF_OK ? 0 : 1;
}

int main(int argc, char **argv) {
  if (argc < 2) return usage_error("%s", "no command");
  if (!strcmp(argv[1], "build")) return cmd_build(argc, argv);
  if (!strcmp(argv[1], "info")) return cmd_info(argc, argv);
  if (!strcmp(argv[1], "verify")) return cmd_verify(argc, argv);
  if (!strcmp(argv[1], "--help") || !strcmp(argv[1], "-h")) {
    printf("%s", USAGE);
    return 0;
  }
  return usage_error("unknown command '%s'", argv[1]);
}
