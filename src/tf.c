/* Transfer functions: parsing a spec ("ramp:A,B,K", a preset, a JSON file)
 * into control points, sampling them into a table of RF_TF_TABLE entries over
 * s in [0, 1] (entry i at s = i / (RF_TF_TABLE - 1)), and the opacity
 * correction for a sampling step.
 *
 * Invariants: an entry whose base alpha is 0 has corrected alpha exactly 0,
 * one whose base alpha is 1 stays 1; rf_tf_range_is_empty maps values to table
 * entries with the same float arithmetic as the sampler, so a range it calls
 * empty cannot yield a non-zero opacity (exact empty-space skipping).
 */
#include <errno.h>
#include <float.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include <jansson.h>

#include "rf_internal.h"
#include "tf_internal.h"

#define RF__TF_MAX_POINTS 256
#define RF__TF_MAX_FILE (16 << 20) /* largest JSON file read */

typedef struct tf_point {
  double s, rgba[4];
} tf_point;

struct rf_tf {
  double lo, hi;
  int range_set;                 /* the spec chose its own range */
  int prepared;
  float base[RF_TF_TABLE * 4];   /* uncorrected: alpha per world unit */
  float table[RF_TF_TABLE * 4];  /* prepared: alpha per sample */
  /* prepared: entries below i with non-zero alpha, and entries j < i whose
   * alpha and the next entry's are both zero, so that a range's test costs
   * two reads whatever its width */
  int32_t nonzero[RF_TF_TABLE + 1], zero_pairs[RF_TF_TABLE + 1];
};

/* ---- control points -> table ---- */

/* Piecewise-linear interpolation of the points at s (points sorted, s
 * strictly increasing); constant beyond the ends. */
static void points_eval(const tf_point *p, int n, double s, double out[4]) {
  int k = 0;
  if (s <= p[0].s) {
    memcpy(out, p[0].rgba, sizeof p[0].rgba);
    return;
  }
  while (k + 1 < n && p[k + 1].s < s) k++;
  if (k + 1 >= n) {
    memcpy(out, p[n - 1].rgba, sizeof p[n - 1].rgba);
    return;
  }
  double t = (s - p[k].s) / (p[k + 1].s - p[k].s);
  /* a + t*(b - a): equal ends give exactly a, so a zero span stays zero. */
  for (int c = 0; c < 4; c++) out[c] = p[k].rgba[c] + t * (p[k + 1].rgba[c] - p[k].rgba[c]);
}

static void tf_fill(rf_tf *tf, const tf_point *p, int n) {
  for (int i = 0; i < RF_TF_TABLE; i++) {
    double v[4];
    points_eval(p, n, (double)i / (RF_TF_TABLE - 1), v);
    for (int c = 0; c < 4; c++) {
      double x = v[c] < 0 ? 0 : v[c] > 1 ? 1 : v[c];
      tf->base[4 * i + c] = (float)x;
    }
  }
}

static rf_status tf_new(rf_tf **out, const tf_point *p, int n) {
  rf_tf *tf = calloc(1, sizeof *tf);
  if (!tf) return RF_ENOMEM;
  tf->lo = 0;
  tf->hi = 1;
  tf_fill(tf, p, n);
  *out = tf;
  return RF_OK;
}

/* ---- strict number parsing ---- */

/* Parse a finite double filling [s, end) exactly: no blanks, no garbage. */
static int parse_finite(const char *s, const char *end, double *out) {
  char buf[64];
  size_t len = (size_t)(end - s);
  if (len == 0 || len >= sizeof buf) return -1;
  memcpy(buf, s, len);
  buf[len] = '\0';
  if (buf[0] == ' ' || buf[0] == '\t' || buf[0] == '\n') return -1;
  char *e;
  errno = 0;
  double v = strtod(buf, &e);
  if (*e != '\0' || errno == ERANGE || !isfinite(v)) return -1;
  *out = v;
  return 0;
}

/* ---- "ramp:A,B,K" ---- */

static rf_status ramp_parse(const char *spec, const char *args, rf_tf **out, char *errbuf,
                            size_t errlen) {
  double v[3];
  const char *names = "ABK", *p = args;
  for (int i = 0; i < 3; i++) {
    const char *end = i < 2 ? strchr(p, ',') : p + strlen(p);
    if (!end)
      return rf__errf(errbuf, errlen, RF_EINVAL,
                      "transfer function '%s': want ramp:A,B,K (three numbers)", spec);
    if (parse_finite(p, end, &v[i]) != 0)
      return rf__errf(errbuf, errlen, RF_EINVAL,
                      "transfer function '%s': %c is not a finite number", spec, names[i]);
    p = end + 1;
  }
  if (!(v[0] >= 0 && v[0] < v[1] && v[1] <= 1))
    return rf__errf(errbuf, errlen, RF_ERANGE,
                    "transfer function '%s': want 0 <= A < B <= 1", spec);
  if (!(v[2] >= 0 && v[2] <= 1))
    return rf__errf(errbuf, errlen, RF_ERANGE, "transfer function '%s': want 0 <= K <= 1", spec);
  double a = v[0], b = v[1], k = v[2];
  tf_point pt[4] = {{0, {0, 0, 0, 0}}, {a, {a, a, a, 0}}, {b, {b, b, b, k}}, {1, {1, 1, 1, k}}};
  /* Drop the duplicate end points when A == 0 or B == 1. */
  tf_point *first = a > 0 ? pt : pt + 1;
  int n = (int)(pt + 4 - first) - (b < 1 ? 0 : 1);
  return tf_new(out, first, n);
}

/* ---- presets (rf-gen's uint8 data sets, range [0, 255]) ---- */

typedef struct tf_preset {
  const char *name;
  const char *description;
  int n;
  tf_point pts[10]; /* s given in value units (0..255), scaled at build time */
} tf_preset;

static const tf_preset presets[] = {
    /* Background clear, ventricles (~40) blue, brain (~115) translucent red,
     * skull (~250) a faint white shell: the inside shows through. */
    {"head",
     "rf-gen head: blue ventricles, translucent red brain, faint white skull shell (shade it)",
     9,
     {{0, {0, 0, 0, 0}},
      {25, {0.20, 0.30, 0.80, 0}},
      {40, {0.30, 0.50, 1.00, 0.080}},
      {69, {0.60, 0.30, 0.30, 0}},
      {107, {0.90, 0.45, 0.35, 0.015}},
      {128, {0.95, 0.55, 0.45, 0.030}},
      {158, {0.95, 0.75, 0.65, 0}},
      {230, {1.00, 0.97, 0.92, 0.040}},
      {255, {1.00, 1.00, 1.00, 0.080}}}},
    /* Background clear; spheres (~200) orange-white and nearly opaque. */
    {"spheres", "rf-gen spheres: clear background, orange-white nearly opaque spheres", 5,
     {{0, {0, 0, 0, 0}},
      {90, {0.90, 0.50, 0.20, 0}},
      {160, {1.00, 0.75, 0.35, 0.30}},
      {200, {1.00, 0.90, 0.60, 0.60}},
      {255, {1.00, 1.00, 1.00, 0.80}}}},
    /* Nonzero opacity everywhere: no cell is empty, no ray ends early. */
    {"transparent", "grey, opacity 0.002 per unit at every value: nothing skipped, no early end",
     2, {{0, {0, 0, 0, 0.002}}, {255, {1, 1, 1, 0.002}}}},
};

#define N_PRESETS (sizeof presets / sizeof presets[0])

size_t rf_tf_preset_count(void) { return N_PRESETS; }

const char *rf_tf_preset_name(size_t i) { return i < N_PRESETS ? presets[i].name : NULL; }

const char *rf_tf_preset_description(size_t i) {
  return i < N_PRESETS ? presets[i].description : NULL;
}

static const tf_preset *preset_find(const char *name) {
  for (size_t i = 0; i < sizeof presets / sizeof presets[0]; i++)
    if (strcmp(presets[i].name, name) == 0) return &presets[i];
  return NULL;
}

static rf_status preset_build(const tf_preset *ps, rf_tf **out) {
  tf_point p[10];
  for (int i = 0; i < ps->n; i++) {
    p[i] = ps->pts[i];
    p[i].s /= 255.0;
  }
  rf_status st = tf_new(out, p, ps->n);
  if (st != RF_OK) return st;
  (*out)->lo = 0;
  (*out)->hi = 255;
  (*out)->range_set = 1;
  return RF_OK;
}

/* ---- JSON files ---- */

static rf_status json_num(const json_t *j, double *out) {
  if (!json_is_number(j)) return RF_EFORMAT;
  *out = json_number_value(j);
  return isfinite(*out) ? RF_OK : RF_EFORMAT;
}

static rf_status json_point(const char *path, const json_t *a, int i, const tf_point *prev,
                            tf_point *pt, char *errbuf, size_t errlen) {
  if (!json_is_array(a) || json_array_size(a) != 5)
    return rf__errf(errbuf, errlen, RF_EFORMAT,
                    "%s: points[%d] is not an array [s, r, g, b, alpha]", path, i);
  for (int c = 0; c < 5; c++) {
    double v;
    if (json_num(json_array_get(a, (size_t)c), &v) != RF_OK || v < 0 || v > 1)
      return rf__errf(errbuf, errlen, RF_ERANGE,
                      "%s: points[%d][%d] is not a number in [0, 1]", path, i, c);
    if (c == 0) pt->s = v;
    else pt->rgba[c - 1] = v;
  }
  if (prev && !(pt->s > prev->s))
    return rf__errf(errbuf, errlen, RF_EFORMAT,
                    "%s: points[%d]: s must be strictly increasing", path, i);
  return RF_OK;
}

static rf_status json_points(const char *path, const json_t *arr, tf_point *p, int *n,
                             char *errbuf, size_t errlen) {
  if (!json_is_array(arr) || json_array_size(arr) < 1)
    return rf__errf(errbuf, errlen, RF_EFORMAT, "%s: \"points\" must be a non-empty array",
                    path);
  if (json_array_size(arr) > RF__TF_MAX_POINTS)
    return rf__errf(errbuf, errlen, RF_ERANGE, "%s: more than %d points", path,
                    RF__TF_MAX_POINTS);
  *n = (int)json_array_size(arr);
  for (int i = 0; i < *n; i++) {
    rf_status st = json_point(path, json_array_get(arr, (size_t)i), i, i ? &p[i - 1] : NULL,
                              &p[i], errbuf, errlen);
    if (st != RF_OK) return st;
  }
  return RF_OK;
}

static rf_status json_range(const char *path, const json_t *r, double range[2], char *errbuf,
                            size_t errlen) {
  if (!json_is_array(r) || json_array_size(r) != 2 ||
      json_num(json_array_get(r, 0), &range[0]) != RF_OK ||
      json_num(json_array_get(r, 1), &range[1]) != RF_OK || !(range[0] < range[1]))
    return rf__errf(errbuf, errlen, RF_ERANGE,
                    "%s: \"range\" must be [lo, hi] with finite lo < hi", path);
  return RF_OK;
}

static rf_status json_check_keys(const char *path, json_t *root, char *errbuf, size_t errlen) {
  const char *key;
  json_t *val;
  json_object_foreach(root, key, val) {
    (void)val;
    if (strcmp(key, "points") && strcmp(key, "range") && strcmp(key, "comment"))
      return rf__errf(errbuf, errlen, RF_EFORMAT, "%s: unknown key \"%s\"", path, key);
  }
  return RF_OK;
}

static rf_status json_build(const char *path, json_t *root, rf_tf **out, char *errbuf,
                            size_t errlen) {
  tf_point p[RF__TF_MAX_POINTS];
  double range[2] = {0, 1};
  int n = 0;
  if (!json_is_object(root))
    return rf__errf(errbuf, errlen, RF_EFORMAT, "%s: top level is not a JSON object", path);
  rf_status st = json_check_keys(path, root, errbuf, errlen);
  if (st == RF_OK) st = json_points(path, json_object_get(root, "points"), p, &n, errbuf, errlen);
  json_t *r = json_object_get(root, "range");
  if (st == RF_OK && r) st = json_range(path, r, range, errbuf, errlen);
  if (st == RF_OK) st = tf_new(out, p, n);
  if (st == RF_OK && r) {
    st = rf_tf_set_range(*out, range[0], range[1]);
    if (st != RF_OK) {
      rf_tf_close(out);
      return rf__errf(errbuf, errlen, st, "%s: \"range\" is too narrow or too wide for float",
                      path);
    }
    (*out)->range_set = 1;
  }
  return st;
}

/* A JSON file: RayFront's own format, or ParaView presets (name picks one
 * of them; NULL the first). */
static rf_status json_file(const char *path, const char *name, rf_tf **out, char *errbuf,
                           size_t errlen) {
  json_error_t jerr;
  struct stat sb;
  rf_status st;
  /* Refuse FIFOs, devices and directories before opening: fopen of a FIFO
   * would wait for a writer forever. */
  if (stat(path, &sb) == 0 && !S_ISREG(sb.st_mode))
    return rf__errf(errbuf, errlen, RF_EIO, "%s: not a regular file", path);
  FILE *f = fopen(path, "rb");
  if (!f) {
    st = errno == ENOENT ? RF_ENOENT : RF_EIO;
    return rf__errf(errbuf, errlen, st, "%s: cannot open: %s", path, strerror(errno));
  }
  if (fseek(f, 0, SEEK_END) != 0 || ftell(f) < 0 || ftell(f) > RF__TF_MAX_FILE) {
    fclose(f);
    return rf__errf(errbuf, errlen, RF_ERANGE, "%s: not a file of at most %d bytes", path,
                    RF__TF_MAX_FILE);
  }
  rewind(f);
  json_t *root = json_loadf(f, JSON_REJECT_DUPLICATES, &jerr);
  fclose(f);
  if (!root)
    return rf__errf(errbuf, errlen, RF_EFORMAT, "%s:%d:%d: %s", path, jerr.line, jerr.column,
                    jerr.text);
  if (rf__tf_is_paraview(root)) st = rf__tf_paraview(path, root, name, out, errbuf, errlen);
  else if (name)
    st = rf__errf(errbuf, errlen, RF_EINVAL, "%s: '#%s' picks a ParaView preset, but this is "
                  "a RayFront tf file", path, name);
  else st = json_build(path, root, out, errbuf, errlen);
  json_decref(root);
  return st;
}

/* "PATH" or "PATH#NAME" (a preset in a ParaView file): a path that exists
 * as given wins over a '#' split. */
static rf_status json_spec(const char *spec, rf_tf **out, char *errbuf, size_t errlen) {
  const char *hash = strrchr(spec, '#');
  if (!hash || access(spec, F_OK) == 0) return json_file(spec, NULL, out, errbuf, errlen);
  size_t n = (size_t)(hash - spec);
  char *path = malloc(n + 1);
  if (!path) return rf__errf(errbuf, errlen, RF_ENOMEM, "transfer function: out of memory");
  memcpy(path, spec, n);
  path[n] = '\0';
  rf_status st = json_file(path, hash + 1, out, errbuf, errlen);
  free(path);
  return st;
}

/* ---- public API ---- */

static int ends_with(const char *s, const char *suffix) {
  size_t n = strlen(s), m = strlen(suffix);
  return n >= m && strcmp(s + n - m, suffix) == 0;
}

rf_status rf_tf_parse(const char *spec, rf_tf **out, char *errbuf, size_t errlen) {
  if (!out) return rf__errf(errbuf, errlen, RF_EINVAL, "transfer function: no output pointer");
  *out = NULL;
  if (!spec || !*spec) return rf__errf(errbuf, errlen, RF_EINVAL, "transfer function: empty spec");
  if (strncmp(spec, "ramp:", 5) == 0) return ramp_parse(spec, spec + 5, out, errbuf, errlen);
  if (strncmp(spec, "file:", 5) == 0) {
    if (!spec[5]) return rf__errf(errbuf, errlen, RF_EINVAL, "transfer function 'file:': no path");
    return json_spec(spec + 5, out, errbuf, errlen);
  }
  const char *hash = strrchr(spec, '#');
  if (ends_with(spec, ".json") || (hash && hash - spec >= 5 && strncmp(hash - 5, ".json", 5) == 0))
    return json_spec(spec, out, errbuf, errlen);
  const tf_preset *ps = preset_find(spec);
  if (ps) return preset_build(ps, out);
  return rf__errf(errbuf, errlen, RF_EINVAL,
                  "unknown transfer function '%s' (want ramp:A,B,K, head, spheres, "
                  "transparent, file:PATH or PATH.json[#PRESET])",
                  spec);
}

rf_status rf__tf_from_table(rf_tf **out, const float *table, double lo, double hi) {
  rf_tf *tf = calloc(1, sizeof *tf);
  if (!tf) return RF_ENOMEM;
  for (int i = 0; i < RF_TF_TABLE * 4; i++) {
    float x = table[i];
    tf->base[i] = x > 0 ? (x < 1 ? x : 1) : 0; /* NaN to 0 */
  }
  rf_status st = rf_tf_set_range(tf, lo, hi);
  if (st != RF_OK) {
    free(tf);
    return st;
  }
  tf->range_set = 1;
  *out = tf;
  return RF_OK;
}

void rf_tf_close(rf_tf **tf) {
  if (!tf || !*tf) return;
  free(*tf);
  *tf = NULL;
}

rf_status rf_tf_set_range(rf_tf *tf, double lo, double hi) {
  if (!tf || !isfinite(lo) || !isfinite(hi) || !(lo < hi)) return RF_EINVAL;
  /* The sampler works in float: lo and 1/(hi-lo) must be finite floats and
   * 1/(hi-lo) non-zero, or s would be NaN or constant. */
  double inv = 1.0 / (hi - lo);
  if (!isfinite(inv) || fabs(lo) > FLT_MAX || inv > FLT_MAX || (float)inv == 0.0f)
    return RF_ERANGE;
  tf->lo = lo;
  tf->hi = hi;
  return RF_OK;
}

void rf_tf_get_range(const rf_tf *tf, double *lo, double *hi) {
  if (lo) *lo = tf->lo;
  if (hi) *hi = tf->hi;
}

int rf_tf_range_is_set(const rf_tf *tf) { return tf->range_set; }

/* 1 - (1 - a)^dt, computed as -expm1(dt * log1p(-a)) for accuracy at small
 * a; the ends are pinned so 0 stays exactly 0 (never -0) and 1 stays 1. */
static float alpha_correct(float a, double dt) {
  if (a <= 0.0f) return 0.0f;
  if (a >= 1.0f) return 1.0f;
  double c = -expm1(dt * log1p(-(double)a));
  return c < 0 ? 0.0f : c > 1 ? 1.0f : (float)c;
}

rf_status rf_tf_prepare(rf_tf *tf, double dt) {
  if (!tf || !isfinite(dt) || !(dt > 0)) return RF_EINVAL;
  for (int i = 0; i < RF_TF_TABLE; i++) {
    memcpy(&tf->table[4 * i], &tf->base[4 * i], 3 * sizeof(float));
    tf->table[4 * i + 3] = alpha_correct(tf->base[4 * i + 3], dt);
  }
  tf->nonzero[0] = tf->zero_pairs[0] = 0;
  for (int i = 0; i < RF_TF_TABLE; i++) {
    const int z = tf->table[4 * i + 3] == 0.0f;
    tf->nonzero[i + 1] = tf->nonzero[i] + !z;
    tf->zero_pairs[i + 1] =
        tf->zero_pairs[i] + (z && i + 1 < RF_TF_TABLE && tf->table[4 * i + 7] == 0.0f);
  }
  tf->prepared = 1;
  return RF_OK;
}

const float *rf_tf_table(const rf_tf *tf) { return tf->prepared ? tf->table : NULL; }

void rf_tf_scale(const rf_tf *tf, float *lo, float *inv_range) {
  if (lo) *lo = (float)tf->lo;
  if (inv_range) *inv_range = (float)(1.0 / (tf->hi - tf->lo));
}

/* The table position of value v, in the sampler's float arithmetic. */
static float tf_pos(float v, float lo, float inv) {
  float s = (v - lo) * inv;
  s = s < 0.0f ? 0.0f : s > 1.0f ? 1.0f : s;
  return s * (float)(RF_TF_TABLE - 1);
}

int rf__tf_range_may_hold_empty(const rf_tf *tf, float vlo, float vhi) {
  if (!tf || !tf->prepared || !(vlo <= vhi)) return 0;
  float lo, inv;
  rf_tf_scale(tf, &lo, &inv);
  int i0 = (int)floorf(tf_pos(vlo, lo, inv)), i1 = (int)floorf(tf_pos(vhi, lo, inv)) + 1;
  if (i1 > RF_TF_TABLE - 1) i1 = RF_TF_TABLE - 1;
  return i0 < i1 && tf->zero_pairs[i1] - tf->zero_pairs[i0] > 0; /* some i in [i0, i1) */
}

void rf__tf_empty_sig_of(const rf_tf *tf, rf__tf_empty_sig *out) {
  memset(out, 0, sizeof *out);
  if (!tf || !tf->prepared) return;
  out->prepared = 1;
  rf_tf_scale(tf, &out->lo, &out->inv);
  memcpy(out->nonzero, tf->nonzero, sizeof out->nonzero);
}

int rf_tf_range_is_empty(const rf_tf *tf, float vlo, float vhi) {
  if (!tf || !tf->prepared || !(vlo <= vhi)) return 0; /* NaN or unprepared: not empty */
  float lo, inv;
  rf_tf_scale(tf, &lo, &inv);
  /* float arithmetic is monotonic, so every v in [vlo, vhi] lands in
   * [x0, x1]; interpolation reads entries floor(x) and floor(x) + 1. */
  float x0 = tf_pos(vlo, lo, inv), x1 = tf_pos(vhi, lo, inv);
  int i0 = (int)floorf(x0), i1 = (int)floorf(x1) + 1;
  if (i1 > RF_TF_TABLE - 1) i1 = RF_TF_TABLE - 1;
  return tf->nonzero[i1 + 1] - tf->nonzero[i0] == 0; /* no entry in [i0, i1] */
}
