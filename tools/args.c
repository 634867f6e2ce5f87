/* rf-render's option parser: one table of options (name, kind, target, range,
 * help) drives parsing, error lines and --help alike. Both "--opt=value" and
 * "--opt value" are accepted; the last occurrence of an option wins.
 *
 * Every bad command line gives exactly one line on err naming the option and
 * the value ("rf-render: --cell: '0' is not an integer in [2, 1024]") and exit
 * code 2: unknown options, missing values, NaN/inf, out-of-range numbers,
 * trailing garbage, overflow, bad output patterns.
 */
#include "args.h"

#include <ctype.h>
#include <errno.h>
#include <math.h>
#include <stddef.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#define ERRLEN 512
#define PATTERN_MAX 4096
#define RF_ARGS_MAX_PROVIDERS 16

typedef enum kind { K_INT, K_DBL, K_FLAG, K_STR, K_CHOICE, K_FN } kind;

/* Open ends of a K_DBL range. */
#define LO_OPEN 1
#define HI_OPEN 2

typedef struct opt opt;
typedef int (*opt_fn)(rf_render_opts *o, const opt *op, const char *val, char *err);

typedef struct choice {
  const char *name;
  int value;
} choice;

struct opt {
  const char *name;
  kind kind;
  size_t off;       /* target field in rf_render_opts (all kinds but K_FN) */
  double lo, hi;    /* K_INT inclusive; K_DBL per `open` */
  int open;
  opt_fn fn;        /* K_FN */
  const char *arg;  /* value placeholder for --help */
  const char *help;
  const choice *choices; /* K_CHOICE: the names, NULL-terminated; the field an int-sized enum */
};

#define OFF(field) offsetof(rf_render_opts, field)

/* ---- value parsing ---- */

static int bad(char *err, const opt *op, const char *val, const char *what) {
  snprintf(err, ERRLEN, "--%s: '%s' %s", op->name, val, what);
  return -1;
}

/* [s, end) into buf as a string; -1 if empty, too long or starting blank. */
static int copy_value(const char *s, const char *end, char *buf, size_t cap) {
  size_t n = (size_t)(end - s);
  if (n == 0 || n >= cap || isspace((unsigned char)s[0])) return -1;
  memcpy(buf, s, n);
  buf[n] = '\0';
  return 0;
}

static int parse_i64(const char *s, const char *end, long long *out) {
  char buf[32];
  if (copy_value(s, end, buf, sizeof buf) != 0) return -1;
  char *e;
  errno = 0;
  long long v = strtoll(buf, &e, 10);
  if (*e || errno == ERANGE) return -1;
  *out = v;
  return 0;
}

static int parse_dbl(const char *s, const char *end, double *out) {
  char buf[64];
  if (copy_value(s, end, buf, sizeof buf) != 0) return -1;
  char *e;
  errno = 0;
  double v = strtod(buf, &e);
  if (*e || errno == ERANGE || !isfinite(v)) return -1;
  *out = v;
  return 0;
}

static int in_range(const opt *op, double v) {
  int lo_ok = (op->open & LO_OPEN) ? v > op->lo : v >= op->lo;
  int hi_ok = (op->open & HI_OPEN) ? v < op->hi : v <= op->hi;
  return lo_ok && hi_ok;
}

/* "an integer in [2, 1024]" / "a number in (0, 180)" / "a number > 0". */
static const char *range_text(const opt *op, int integer, char *buf, size_t n) {
  const char *what = integer ? "is not an integer" : "is not a number";
  if (isinf(op->lo) && isinf(op->hi)) {
    snprintf(buf, n, "%s", integer ? what : "is not a finite number");
  } else if (isinf(op->hi)) {
    snprintf(buf, n, "%s %s %.15g", what, (op->open & LO_OPEN) ? ">" : ">=", op->lo);
  } else {
    snprintf(buf, n, "%s in %c%.15g, %.15g%c", what, (op->open & LO_OPEN) ? '(' : '[', op->lo,
             op->hi, (op->open & HI_OPEN) ? ')' : ']');
  }
  return buf;
}

/* One number of a list (or the whole value): [s, end) must be a number in
 * op's range. */
static int int_in(const opt *op, const char *val, const char *s, const char *end,
                  long long *out, char *err) {
  char what[96];
  if (parse_i64(s, end, out) != 0 || !in_range(op, (double)*out))
    return bad(err, op, val, range_text(op, 1, what, sizeof what));
  return 0;
}

static int dbl_in(const opt *op, const char *val, const char *s, const char *end, double *out,
                  char *err) {
  char what[96];
  if (parse_dbl(s, end, out) != 0 || !in_range(op, *out))
    return bad(err, op, val, range_text(op, 0, what, sizeof what));
  return 0;
}

/* Split val at commas into exactly n numbers (integers or doubles). */
static int list_of(const opt *op, const char *val, int n, int integer, long long *iv,
                   double *dv, char *err) {
  const char *p = val;
  for (int i = 0; i < n; i++) {
    const char *end = i + 1 < n ? strchr(p, ',') : p + strlen(p);
    if (!end || (i + 1 == n && strchr(p, ','))) {
      char what[96];
      snprintf(what, sizeof what, "is not %d comma-separated numbers", n);
      return bad(err, op, val, what);
    }
    int r = integer ? int_in(op, val, p, end, &iv[i], err) : dbl_in(op, val, p, end, &dv[i], err);
    if (r != 0) return r;
    p = end + 1;
  }
  return 0;
}

static int pick(const opt *op, const char *val, const choice *c, int *out, char *err) {
  char what[160] = "is not one of ";
  for (int i = 0; c[i].name; i++) {
    if (strcmp(val, c[i].name) == 0) {
      *out = c[i].value;
      return 0;
    }
    strncat(what, c[i].name, sizeof what - strlen(what) - 3);
    if (c[i + 1].name) strcat(what, ", ");
  }
  return bad(err, op, val, what);
}

/* ---- K_CHOICE names ---- */

static const choice traversals[] = {{"rayfront", RF_TRAVERSAL_RAYFRONT},
                                    {"scanline", RF_TRAVERSAL_SCANLINE},
                                    {"spiral", RF_TRAVERSAL_SPIRAL},
                                    {"hilbert", RF_TRAVERSAL_HILBERT},
                                    {NULL, 0}};

static const choice projections[] = {
    {"parallel", RF_PROJECTION_PARALLEL}, {"perspective", RF_PROJECTION_PERSPECTIVE}, {NULL, 0}};

static const choice fetch_modes[] = {{"auto", RF_FETCH_AHEAD_AUTO},
                                     {"always", RF_FETCH_AHEAD_ALWAYS},
                                     {"never", RF_FETCH_AHEAD_NEVER},
                                     {NULL, 0}};

_Static_assert(sizeof(rf_traversal) == sizeof(int) && sizeof(rf_projection) == sizeof(int) &&
                   sizeof(rf_fetch_ahead) == sizeof(int),
               "K_CHOICE stores an int into the enum field");

/* ---- option handlers (K_FN) ---- */

/* The back-ends the registry lists (rf_provider_entry_at). */
static int fn_provider(rf_render_opts *o, const opt *op, const char *val, char *err) {
  choice c[RF_ARGS_MAX_PROVIDERS + 1];
  int n = 0, v;
  for (const rf_provider_entry *e; n < RF_ARGS_MAX_PROVIDERS && (e = rf_provider_entry_at(n));)
    c[n] = (choice){e->name, n}, n++;
  c[n] = (choice){NULL, 0};
  if (pick(op, val, c, &v, err) != 0) return -1;
  o->provider = rf_provider_entry_at(v)->name;
  return 0;
}

static int fn_dtype(rf_render_opts *o, const opt *op, const char *val, char *err) {
  static const choice c[] = {{"uint8", RF_DTYPE_UINT8},
                             {"uint16", RF_DTYPE_UINT16},
                             {"int16", RF_DTYPE_INT16},
                             {"float32", RF_DTYPE_FLOAT32},
                             {NULL, 0}};
  int v;
  if (pick(op, val, c, &v, err) != 0) return -1;
  o->hints.have_dtype = 1;
  o->hints.dtype = (rf_dtype)v;
  return 0;
}

static int fn_dims(rf_render_opts *o, const opt *op, const char *val, char *err) {
  long long d[3];
  if (list_of(op, val, 3, 1, d, NULL, err) != 0) return -1;
  o->hints.have_dims = 1;
  for (int i = 0; i < 3; i++) o->hints.dims[i] = (int64_t)d[i];
  return 0;
}

static int fn_spacing(rf_render_opts *o, const opt *op, const char *val, char *err) {
  double s[3];
  if (list_of(op, val, 3, 0, NULL, s, err) != 0) return -1;
  o->hints.have_spacing = 1;
  memcpy(o->hints.spacing, s, sizeof s);
  return 0;
}

/* --level=N|auto: a resolution level of the input (a brick store's or an
 * OME-Zarr multiscale's); auto is resolved once the input is known. */
static int fn_level(rf_render_opts *o, const opt *op, const char *val, char *err) {
  long long l;
  if (strcmp(val, "auto") == 0) {
    o->level_auto = 1;
    o->hints.level = 0;
    return 0;
  }
  if (parse_i64(val, val + strlen(val), &l) != 0 || !in_range(op, (double)l))
    return bad(err, op, val, "is not 'auto' or an integer in [0, 64]");
  o->level_auto = 0;
  o->hints.level = (int32_t)l;
  return 0;
}

static int fn_step(rf_render_opts *o, const opt *op, const char *val, char *err) {
  double v;
  if (dbl_in(op, val, val, val + strlen(val), &v, err) != 0) return -1;
  o->settings.step = v;
  o->step_given = 1;
  return 0;
}

static int fn_channel(rf_render_opts *o, const opt *op, const char *val, char *err) {
  long long l[1];
  if (list_of(op, val, 1, 1, l, NULL, err) != 0) return -1;
  o->hints.channel = (int32_t)l[0];
  return 0;
}

static int fn_time(rf_render_opts *o, const opt *op, const char *val, char *err) {
  long long l[1];
  if (list_of(op, val, 1, 1, l, NULL, err) != 0) return -1;
  o->hints.time = (int32_t)l[0];
  return 0;
}

static int fn_series(rf_render_opts *o, const opt *op, const char *val, char *err) {
  (void)op;
  if (!*val || strlen(val) > 64) {
    snprintf(err, ERRLEN, "--series: '%s' is not a DICOM UID (1 to 64 characters)", val);
    return -1;
  }
  o->hints.series = val;
  return 0;
}

static int fn_range(rf_render_opts *o, const opt *op, const char *val, char *err) {
  double r[2];
  if (list_of(op, val, 2, 0, NULL, r, err) != 0) return -1;
  if (!(r[0] < r[1])) return bad(err, op, val, "needs LO < HI");
  /* The tf maps values in float: let it judge whether the range fits. */
  rf_tf *tf = NULL;
  rf_status st = rf_tf_parse("ramp:0,1,1", &tf, NULL, 0);
  if (st == RF_OK) st = rf_tf_set_range(tf, r[0], r[1]);
  rf_tf_close(&tf);
  if (st != RF_OK) return bad(err, op, val, "is too narrow or too wide for float values");
  o->have_range = 1;
  o->range[0] = r[0];
  o->range[1] = r[1];
  return 0;
}

static int fn_size(rf_render_opts *o, const opt *op, const char *val, char *err) {
  long long w, h;
  const char *x = strchr(val, 'x'), *end = val + strlen(val);
  int ok = parse_i64(val, x ? x : end, &w) == 0 && in_range(op, (double)w);
  if (ok && x) ok = parse_i64(x + 1, end, &h) == 0 && in_range(op, (double)h);
  else h = w;
  if (!ok) return bad(err, op, val, "is not N or WxH with integers in [1, 16384]");
  o->settings.width = (int)w;
  o->settings.height = (int)h;
  return 0;
}

static int fn_seed(rf_render_opts *o, const opt *op, const char *val, char *err) {
  char *e;
  errno = 0;
  unsigned long long v = strtoull(val, &e, 10);
  if (!isdigit((unsigned char)val[0]) || *e || errno == ERANGE)
    return bad(err, op, val, "is not an integer in [0, 2^64)");
  o->settings.seed = (uint64_t)v;
  return 0;
}

/* --stripe=ROWS|auto: auto (0) lets the engine choose from the image height
 * and the worker count (rf_render_stripe_height). */
static int fn_stripe(rf_render_opts *o, const opt *op, const char *val, char *err) {
  long long k;
  if (strcmp(val, "auto") == 0) {
    o->settings.stripe = 0;
    return 0;
  }
  if (parse_i64(val, val + strlen(val), &k) != 0 || !in_range(op, (double)k))
    return bad(err, op, val, "is not 'auto' or an integer in [1, 65536]");
  o->settings.stripe = (int)k;
  return 0;
}

static int fn_fpp(rf_render_opts *o, const opt *op, const char *val, char *err) {
  long long k;
  if (strcmp(val, "auto") == 0) {
    o->frames_per_phase_auto = 1;
    o->settings.frames_per_phase = 0;
    return 0;
  }
  if (parse_i64(val, val + strlen(val), &k) != 0 || !in_range(op, (double)k))
    return bad(err, op, val, "is not 'auto' or an integer in [1, 100000]");
  o->frames_per_phase_auto = 0;
  o->settings.frames_per_phase = (int)k;
  return 0;
}

static int fn_tf(rf_render_opts *o, const opt *op, const char *val, char *err) {
  rf_tf *tf = NULL;
  char e[ERRLEN - 64];
  if (rf_tf_parse(val, &tf, e, sizeof e) != RF_OK) {
    snprintf(err, ERRLEN, "--%s: %s", op->name, e);
    return -1;
  }
  rf_tf_close(&tf);
  o->tf_spec = val;
  return 0;
}

static int fn_threshold(rf_render_opts *o, const opt *op, const char *val, char *err) {
  double v;
  if (dbl_in(op, val, val, val + strlen(val), &v, err) != 0) return -1;
  /* The engine compares in float: a value that rounds to 0 would stop nothing. */
  if (!((float)v > 0.0f)) return bad(err, op, val, "is too small: as a float opacity it is 0");
  o->settings.opacity_threshold = (float)v;
  return 0;
}

/* SIZE: bytes, or a number with K, M, G or T (powers of 1024), an optional B. */
static int fn_memory(rf_render_opts *o, const opt *op, const char *val, char *err) {
  char *e;
  errno = 0;
  double v = strtod(val, &e);
  double unit = 1;
  if (e != val && *e) {
    const char *u = strchr("KMGT", toupper((unsigned char)*e));
    if (u && *e) unit = (double)(1ull << (10 * (int)(u - "KMGT" + 1))), e++;
    if (*e == 'i' && unit > 1) e++;
    if (toupper((unsigned char)*e) == 'B') e++;
  }
  if (e == val || *e || errno == ERANGE || !isfinite(v) || !(v * unit >= 1048576.0) ||
      v * unit > 1152921504606846976.0 || !isdigit((unsigned char)val[0]))
    return bad(err, op, val, "is not a size from 1M to 1024P (a number of bytes, or with K, M, G or T)");
  o->memory = (uint64_t)(v * unit);
  return 0;
}

static int fn_noskip(rf_render_opts *o, const opt *op, const char *val, char *err) {
  (void)op, (void)val, (void)err;
  o->settings.skip_empty = 0;
  return 0;
}

static int fn_shading(rf_render_opts *o, const opt *op, const char *val, char *err) {
  (void)op, (void)val, (void)err;
  o->settings.shading = 1;
  return 0;
}

static int fn_light(rf_render_opts *o, const opt *op, const char *val, char *err) {
  double v[2];
  if (list_of(op, val, 2, 0, NULL, v, err) != 0) return -1;
  if (!(fabs(v[1]) <= 90.0)) return bad(err, op, val, "needs AZ,EL with EL in [-90, 90]");
  o->settings.light = 1;
  o->settings.light_azimuth = v[0];
  o->settings.light_elevation = v[1];
  return 0;
}

static int fn_shadows(rf_render_opts *o, const opt *op, const char *val, char *err) {
  (void)op, (void)val, (void)err;
  o->settings.light = o->settings.shadows = 1;
  return 0;
}

static int fn_shadow_res(rf_render_opts *o, const opt *op, const char *val, char *err) {
  long long v;
  if (int_in(op, val, val, val + strlen(val), &v, err) != 0) return -1;
  o->settings.shadow_res = (int)v;
  o->shadow_res_given = 1;
  return 0;
}

/* auto, or a level 0..RF_SHADOW_LEVEL_MAX */
static int fn_shadow_level(rf_render_opts *o, const opt *op, const char *val, char *err) {
  long long v;
  if (strcmp(val, "auto") == 0) {
    o->shadow_level_auto = 1;
    return 0;
  }
  if (int_in(op, val, val, val + strlen(val), &v, err) != 0) return -1;
  o->shadow_level_auto = 0;
  o->settings.shadow_level = (int)v;
  return 0;
}

/* ---- the table ---- */

#define INF HUGE_VAL
#define INT_OPT(n, field, a, b, arg, help) {n, K_INT, OFF(field), a, b, 0, NULL, arg, help, NULL}
#define DBL_OPT(n, field, a, b, op, arg, help) {n, K_DBL, OFF(field), a, b, op, NULL, arg, help, NULL}
#define STR_OPT(n, field, arg, help) {n, K_STR, OFF(field), 0, 0, 0, NULL, arg, help, NULL}
#define FLAG_OPT(n, field, help) {n, K_FLAG, OFF(field), 0, 0, 0, NULL, NULL, help, NULL}
#define CHOICE_OPT(n, field, c, arg, help) {n, K_CHOICE, OFF(field), 0, 0, 0, NULL, arg, help, c}
#define FN_OPT(n, fn, a, b, op, arg, help) {n, K_FN, 0, a, b, op, fn, arg, help, NULL}
#define FN_FLAG(n, fn, help) {n, K_FN, 0, 0, 0, 0, fn, NULL, help, NULL}

static const opt options[] = {
    FN_OPT("provider", fn_provider, 0, 0, 0, "shm|disk|mpi", "cell provider (shm)"),
    STR_OPT("volume", volume, "PATH",
            "input volume: NRRD, NIfTI-1 (.nii, .nii.gz, .hdr), MetaImage (.mha, .mhd), TIFF "
            "(file, slice directory or glob), HDF5 (FILE.h5[:/dataset]), Zarr / OME-Zarr, or raw "
            "with --dims/--dtype"),
    FN_OPT("dims", fn_dims, 1, 2147483647.0, 0, "X,Y,Z", "raw input: voxels per axis"),
    FN_OPT("dtype", fn_dtype, 0, 0, 0, "uint8|uint16|int16|float32", "raw input: voxel type"),
    FN_OPT("spacing", fn_spacing, RF_SPACING_MIN, RF_SPACING_MAX, 0, "SX,SY,SZ",
           "voxel spacing: a raw input's (1,1,1), or in place of a file's own"),
    FN_OPT("level", fn_level, 0, 64, 0, "N|auto",
           "resolution level of a store or OME-Zarr multiscale (0); auto: the coarsest whose "
           "voxel is no larger than a pixel"),
    FN_OPT("channel", fn_channel, 0, 2147483647.0, 0, "N", "OME-Zarr input: the index on axis c (0)"),
    FN_OPT("time", fn_time, 0, 2147483647.0, 0, "N", "OME-Zarr input: the index on axis t (0)"),
    FN_OPT("series", fn_series, 0, 0, 0, "UID", "DICOM directory: the series to read (the only one)"),
    INT_OPT("cell", cell, 2, 1024, "N", "cell edge in voxels (32; a store: its own)"),
    INT_OPT("cache", cache, 1, 16777216, "CELLS", "non-home cells a worker may hold (64)"),
    CHOICE_OPT("fetch-ahead", settings.fetch_ahead, fetch_modes, "auto|always|never",
               "fetch cells ahead of the active one, or when active (auto: when active "
               "where fetches are immediate, as in shm)"),
    INT_OPT("workers", workers, 1, 4096, "N", "worker threads (number of cores)"),
    FN_OPT("stripe", fn_stripe, 1, 65536, 0, "ROWS|auto",
           "rows per screen stripe (auto: height / (4 workers), 1..8)"),
    FN_OPT("seed", fn_seed, 0, 0, 0, "S", "home assignment seed (1)"),
    CHOICE_OPT("traversal", settings.traversal, traversals, "rayfront|scanline|spiral|hilbert",
               "cell / pixel order (rayfront)"),
    CHOICE_OPT("projection", settings.camera.projection, projections, "parallel|perspective",
               "(parallel)"),
    DBL_OPT("azimuth", settings.camera.azimuth, -INF, INF, 0, "DEG", "camera azimuth (30)"),
    DBL_OPT("elevation", settings.camera.elevation, -90, 90, LO_OPEN | HI_OPEN, "DEG",
            "camera elevation (20)"),
    DBL_OPT("zoom", settings.camera.zoom, 0, 1000, LO_OPEN, "Z", "zoom factor (1)"),
    DBL_OPT("fov", settings.camera.fov, RF_FOV_MIN, RF_FOV_MAX, HI_OPEN, "DEG",
            "perspective vertical field of view (30)"),
    INT_OPT("frames", settings.frames, 1, 100000, "N", "frames to render (1)"),
    DBL_OPT("rotate", settings.rotate, -360, 360, 0, "DEG", "azimuth step per frame (1)"),
    FN_OPT("frames-per-phase", fn_fpp, 1, 100000, 0, "K|auto",
           "frames rendered in one sweep (auto)"),
    FN_OPT("size", fn_size, 1, 16384, 0, "N|WxH", "image size in pixels (256)"),
    FN_OPT("step", fn_step, 0, INF, LO_OPEN, "S",
           "sample step in world units (half the smallest voxel spacing of the level)"),
    FN_OPT("tf", fn_tf, 0, 0, 0, "SPEC",
           "ramp:A,B,K, a preset (--list-presets), file:PATH or PATH.json[#PRESET] "
           "(RayFront or ParaView JSON) (ramp:0.1,0.9,1)"),
    FN_OPT("range", fn_range, -INF, INF, 0, "LO,HI", "values mapped to the tf (data min,max)"),
    FN_FLAG("shading", fn_shading, "gradient shading, headlight Blinn-Phong"),
    FN_OPT("light", fn_light, -INF, INF, 0, "AZ,EL",
           "directional light towards AZ,EL degrees, fixed to the world (-60,45)"),
    FN_FLAG("shadows", fn_shadows, "shadows from the light, by a light sweep"),
    FN_OPT("shadow-res", fn_shadow_res, 1, 1024, 0, "VOXELS",
           "light grid spacing (4, times 2^L of the auto level)"),
    FN_OPT("shadow-level", fn_shadow_level, 0, RF_SHADOW_LEVEL_MAX, 0, "L|auto",
           "shadows from the volume 2^L times coarser (auto: 0 up to 512 voxels a side, "
           "1 up to 1024, ...)"),
    FN_FLAG("no-skip", fn_noskip, "disable empty-space skipping"),
    FN_OPT("opacity-threshold", fn_threshold, 0, 1, LO_OPEN, "A",
           "early ray termination opacity (0.99)"),
    STR_OPT("output", output, "PATTERN", "PNG frames, e.g. frame-%03d.png (frame.png / frame-%03d.png)"),
    FLAG_OPT("no-output", no_output,
             "write no frames: they stay in memory, so render_s holds no PNG encoding"),
    STR_OPT("stats", stats, "FILE", "write run statistics as JSON"),
    STR_OPT("wave", wave, "PATTERN", "partial image after every wave layer, e.g. wave-%04d.png"),
    FLAG_OPT("quiet", quiet, "no progress bar, no summary line"),
    FLAG_OPT("drop-cache", drop_cache, "disk: drop the store from the page cache first"),
    INT_OPT("io-threads", io_threads, 1, 64, "N", "disk: reader threads (2)"),
    FN_OPT("memory", fn_memory, 0, 0, 0, "SIZE",
           "memory for cache slots, rays and frames held, e.g. 512M, 4G (half the RAM)"),
    DBL_OPT("latency", latency_ms, 0, 1e6, 0, "MS", "mpi: latency added per remote fetch (0)"),
    DBL_OPT("bandwidth", bandwidth_mbs, 0, 1e9, 0, "MBS", "mpi: MB/s cap per remote fetch (0: none)"),
    {"list-presets", K_FLAG, 0, 0, 0, 0, NULL, NULL, "list the named transfer functions", NULL},
    {"help", K_FLAG, 0, 0, 0, 0, NULL, NULL, "this text", NULL},
    {"version", K_FLAG, 0, 0, 0, 0, NULL, NULL, "print the version", NULL},
};

#define NOPTIONS (sizeof options / sizeof options[0])

static const opt *find_opt(const char *name, size_t len) {
  for (size_t i = 0; i < NOPTIONS; i++)
    if (strlen(options[i].name) == len && strncmp(options[i].name, name, len) == 0)
      return &options[i];
  return NULL;
}

/* Store a parsed value into its field. */
static int apply(rf_render_opts *o, const opt *op, const char *val, char *err) {
  char *base = (char *)o;
  long long iv;
  double dv;
  int cv;
  switch (op->kind) {
    case K_INT:
      if (int_in(op, val, val, val + strlen(val), &iv, err) != 0) return -1;
      *(int *)(base + op->off) = (int)iv;
      return 0;
    case K_DBL:
      if (dbl_in(op, val, val, val + strlen(val), &dv, err) != 0) return -1;
      *(double *)(base + op->off) = dv;
      return 0;
    case K_STR:
      if (!*val) return bad(err, op, val, "is empty");
      *(const char **)(base + op->off) = val;
      return 0;
    case K_FLAG:
      *(int *)(base + op->off) = 1;
      return 0;
    case K_CHOICE:
      if (pick(op, val, op->choices, &cv, err) != 0) return -1;
      memcpy(base + op->off, &cv, sizeof cv);
      return 0;
    case K_FN:
      return op->fn(o, op, val, err);
  }
  return -1;
}

/* ---- patterns ---- */

int rf_args_pattern_ints(const char *p) {
  int n = 0;
  for (; *p; p++) {
    if (*p != '%') continue;
    if (*++p == '%') continue;
    while (*p && strchr("-+ #0", *p)) p++;
    for (int d = 0; isdigit((unsigned char)*p); d++, p++)
      if (d == 2) return -1;
    if (*p == '.') {
      p++;
      for (int d = 0; isdigit((unsigned char)*p); d++, p++)
        if (d == 2) return -1;
    }
    if (*p != 'd' && *p != 'i') return -1;
    n++;
  }
  return n;
}

/* A pattern with at most one %d conversion (at least one if `need` names
 * what the number is for), whose expansion for the largest number fits a
 * path. */
static int check_pattern(const char *name, const char *pat, const char *need, int maxnum,
                         char *err) {
  char buf[PATTERN_MAX];
  int n = rf_args_pattern_ints(pat);
  if (n < 0 || n > 1) {
    snprintf(err, ERRLEN,
             "--%s: '%s' may hold only one %%d-style conversion (write %%%% for a literal %%)",
             name, pat);
    return -1;
  }
  if (n == 0 && need) {
    snprintf(err, ERRLEN, "--%s: '%s' needs one %%d-style conversion for %s", name, pat, need);
    return -1;
  }
  int len = snprintf(buf, sizeof buf, pat, maxnum);
  if (len < 0 || (size_t)len >= sizeof buf) {
    snprintf(err, ERRLEN, "--%s: '%s' expands to a path that is too long", name, pat);
    return -1;
  }
  return 0;
}

/* Checks across options, and the settings derived from the opts. */
static int finish(rf_render_opts *o, char *err) {
  int frames = o->settings.frames;
  if (o->no_output && o->output) {
    snprintf(err, ERRLEN, "--no-output and --output=%s together: choose one", o->output);
    return -1;
  }
  if (!o->output && !o->no_output) o->output = frames > 1 ? "frame-%03d.png" : "frame.png";
  char need[64];
  snprintf(need, sizeof need, "%d frames", frames);
  if (o->output && check_pattern("output", o->output, frames > 1 ? need : NULL, frames - 1, err) != 0)
    return -1;
  if (o->wave && check_pattern("wave", o->wave, "the layer number", 999999, err) != 0) return -1;
  if (o->wave && o->settings.traversal != RF_TRAVERSAL_RAYFRONT) {
    snprintf(err, ERRLEN,
             "--wave: only the ray-front has wave layers (--traversal=%s casts one ray at a time)",
             rf_traversal_name(o->settings.traversal));
    return -1;
  }
  if (!o->volume) {
    snprintf(err, ERRLEN, "--volume=PATH is required (see rf-render --help)");
    return -1;
  }
  const int L = o->shadow_level_auto ? 0 : o->settings.shadow_level;
  const int R = o->settings.shadow_res > 0 ? o->settings.shadow_res : RF_SHADOW_RES_DEFAULT;
  if (L > 0 && !o->settings.shadows) {
    snprintf(err, ERRLEN, "--shadow-level=%d: only with --shadows", L);
    return -1;
  }
  if (L > 0 && R % (1 << L) != 0) {
    snprintf(err, ERRLEN, "--shadow-level=%d needs --shadow-res a multiple of %d (it is %d)", L,
             1 << L, R);
    return -1;
  }
  if (L > 0 && strcmp(o->provider, "mpi") == 0 && o->cell % (1 << L) != 0) {
    snprintf(err, ERRLEN,
             "--shadow-level=%d: under --provider=mpi each rank makes the level from its own "
             "cells, so --cell must be a multiple of %d (it is %d)",
             L, 1 << L, o->cell);
    return -1;
  }
  o->settings.cache_cells = o->cache;
  o->settings.workers = o->workers;
  o->progress = !o->quiet && isatty(STDERR_FILENO);
  return 0;
}

/* ---- public ---- */

void rf_args_defaults(rf_render_opts *o, const rf_render_settings *engine) {
  long cores = sysconf(_SC_NPROCESSORS_ONLN);
  memset(o, 0, sizeof *o);
  o->settings = *engine;
  rf_read_hints_default(&o->hints);
  o->provider = "shm";
  o->cell = RF_DEFAULT_CELL;
  o->cache = 64;
  o->workers = cores < 1 ? 1 : cores > 4096 ? 4096 : (int)cores;
  o->tf_spec = "ramp:0.1,0.9,1";
  o->frames_per_phase_auto = 1;
  o->shadow_level_auto = 1;
  o->io_threads = 2;
  rf_render_settings *s = &o->settings;
  s->stripe = 0; /* auto */
  s->seed = 1;
  s->traversal = RF_TRAVERSAL_RAYFRONT;
  s->camera.projection = RF_PROJECTION_PARALLEL;
  s->camera.azimuth = 30;
  s->camera.elevation = 20;
  s->camera.zoom = 1;
  s->camera.fov = 30;
  s->frames = 1;
  s->rotate = 1;
  s->frames_per_phase = 0;
  s->width = s->height = 256;
  s->step = 0.5;
  s->cache_cells = o->cache;
  s->workers = o->workers;
}

/* The value of option op at argv[*i]: after '=', else the next argument
 * unless that is an option. NULL if missing. */
static const char *value_of(int argc, char **argv, int *i, const char *eq) {
  if (eq) return eq + 1;
  if (*i + 1 < argc && strncmp(argv[*i + 1], "--", 2) != 0) return argv[++*i];
  return NULL;
}

/* One argument (and maybe its value). 1: parsed; 0: help/version done;
 * -1: error in err. */
static int parse_one(rf_render_opts *o, int argc, char **argv, int *i, FILE *out, char *err) {
  const char *a = argv[*i];
  if (strcmp(a, "-h") == 0) a = "--help";
  if (strncmp(a, "--", 2) != 0 || !a[2]) {
    snprintf(err, ERRLEN, "unexpected argument '%s' (see rf-render --help)", a);
    return -1;
  }
  const char *name = a + 2, *eq = strchr(name, '=');
  const opt *op = find_opt(name, eq ? (size_t)(eq - name) : strlen(name));
  if (!op) {
    snprintf(err, ERRLEN, "unknown option '%.*s' (see rf-render --help)",
             (int)(eq ? eq - a : (ptrdiff_t)strlen(a)), a);
    return -1;
  }
  if (op->arg == NULL) { /* a flag */
    if (eq) return bad(err, op, eq + 1, "given, but the option takes no value");
    if (strcmp(op->name, "help") == 0) {
      rf_args_usage(out);
      return 0;
    }
    if (strcmp(op->name, "version") == 0) {
      fprintf(out, "rf-render %s\n", RF_VERSION_STRING);
      return 0;
    }
    if (strcmp(op->name, "list-presets") == 0) {
      rf_args_list_presets(out);
      return 0;
    }
    return apply(o, op, "", err) == 0 ? 1 : -1;
  }
  const char *val = value_of(argc, argv, i, eq);
  if (!val) {
    snprintf(err, ERRLEN, "--%s: missing value (--%s=%s)", op->name, op->name, op->arg);
    return -1;
  }
  return apply(o, op, val, err) == 0 ? 1 : -1;
}

int rf_args_parse(rf_render_opts *o, int argc, char **argv, FILE *out, FILE *err) {
  char e[ERRLEN] = "";
  for (int i = 1; i < argc; i++) {
    if (strncmp(argv[i], "--cell", 6) == 0 && (argv[i][6] == '=' || argv[i][6] == '\0'))
      o->cell_given = 1;
    int r = parse_one(o, argc, argv, &i, out, e);
    if (r == 0) return 0;
    if (r < 0) goto fail;
  }
  if (finish(o, e) == 0) return RF_ARGS_RUN;
fail:
  for (char *p = e; *p; p++) /* a value may hold a newline: keep one line */
    if (iscntrl((unsigned char)*p)) *p = '?';
  fprintf(err, "rf-render: %s\n", e);
  return 2;
}

void rf_args_list_presets(FILE *out) {
  for (size_t i = 0; i < rf_tf_preset_count(); i++)
    fprintf(out, "%-12s  %s\n", rf_tf_preset_name(i), rf_tf_preset_description(i));
  fprintf(out,
          "\nAlso: ramp:A,B,K (grey ramp), file:PATH or PATH.json (a RayFront tf file, or a\n"
          "ParaView preset file: PATH.json#NAME picks a preset by name). Presets use the\n"
          "range [0, 255]; --range overrides it. See docs/transfer-functions.md.\n");
}

void rf_args_usage(FILE *out) {
  fprintf(out,
          "usage: rf-render --volume=PATH [options]\n"
          "Parallel volume ray casting with an advancing ray-front (Law & Yagel).\n"
          "Options take --opt=value or --opt value.\n\n");
  for (size_t i = 0; i < NOPTIONS; i++) {
    char left[64];
    const opt *op = &options[i];
    snprintf(left, sizeof left, "--%s%s%s", op->name, op->arg ? "=" : "", op->arg ? op->arg : "");
    if (strlen(left) > 26) fprintf(out, "  %s\n  %-26s  %s\n", left, "", op->help);
    else fprintf(out, "  %-26s  %s\n", left, op->help);
  }
  fprintf(out,
          "\nThe tf's value range is --range if given, else the preset's or file's own\n"
          "range, else the volume's min and max.\n"
          "\nExit status: 0 done (also after --help, --version, --list-presets), 1 an error\n"
          "while running (one line on stderr, no partial output), 2 a bad command line.\n");
}

/* ---- one option at a time (rf-view) ---- */

static const opt *settable(const char *name) {
  const opt *op = find_opt(name, strlen(name));
  static const char *const actions[] = {"help", "version", "list-presets"};
  for (size_t i = 0; op && i < sizeof actions / sizeof actions[0]; i++)
    if (strcmp(op->name, actions[i]) == 0) return NULL;
  return op;
}

int rf_args_is_flag(const char *name) {
  const opt *op = settable(name);
  return op ? op->arg == NULL : -1;
}

int rf_args_set(rf_render_opts *o, const char *name, const char *val, char *err, size_t errlen) {
  char e[ERRLEN] = "";
  const opt *op = settable(name);
  int r = -1;
  if (!op) snprintf(e, sizeof e, "unknown option '--%s'", name);
  else if (op->arg == NULL && val) bad(e, op, val, "given, but the option takes no value");
  else if (op->arg != NULL && !val) snprintf(e, sizeof e, "--%s: missing value", op->name);
  else r = apply(o, op, val ? val : "", e);
  if (r == 0 && strcmp(op->name, "cell") == 0) o->cell_given = 1;
  if (r != 0) {
    for (char *p = e; *p; p++)
      if (iscntrl((unsigned char)*p)) *p = '?';
    snprintf(err, errlen, "%s", e);
  }
  return r;
}
