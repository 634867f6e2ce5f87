/* rf-speed-bench: the speed figures (docs/BENCHMARKS.md, "Speed"), as a table.
 *
 *   kernel    samples/s per core (one worker) on dense u8 and u16 volumes:
 *             every ray crosses the whole volume, nothing is skipped or
 *             terminated, so the time is the sampling kernel plus the sweep;
 *             then the kernel alone: one stored cell's rays served as the
 *             ray-front serves a cell (rf__sample_rays), without the walk,
 *             ray set-up or fetching;
 *   frames    per-frame time for a 256^3 volume at 256^2, step 0.5, on all
 *             cores: dense, sparse (spheres), early-terminating, head (shaded);
 *   uni       ray-front vs scan-line on one worker, 128^3 .. 512^3, image N^2
 *             (the paper's uniprocessor claim; in memory, every cell home);
 *   scaling   1 -> 2 workers on the dense 256^3 frame.
 *
 * Each figure is the best of R renders (--reps, default 3) of a fresh single
 * frame, in wall time and (robust on a shared machine) process CPU time;
 * volumes are cut into cells once per configuration (not timed). The
 * shm provider serves the cells. Usage:
 *   rf-speed-bench [--quick] [--reps=R] [--workers=N] [--cell=E (16)] [--shading=on|off]
 *                  [--only=kernel|frames|uni|scaling] [--case=dense|sparse|early-term|head-shaded]
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "rayfront/rayfront.h"
#include "shm/rf_shm.h"
#include "engine.h" /* the kernel alone (internal: this links the static library) */

typedef struct bench_opts {
  int quick, reps, workers, cell;
  int shading; /* kernel: -1 both, 0 off, 1 on */
  const char *only, *frame_case; /* --only, --case */
} bench_opts;

typedef struct result {
  double best_s;   /* best wall time of one render */
  double cpu_s;    /* process CPU time of the render with the least CPU time */
  double kernel_s; /* sum of the workers' render_s in that render */
  uint64_t samples, rays;
} result;

static double clock_s(clockid_t id) {
  struct timespec t;
  clock_gettime(id, &t);
  return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}
static double now_s(void) { return clock_s(CLOCK_MONOTONIC); }
/* CPU time is robust on a shared machine: waiting for a core is not in it. */
static double cpu_s(void) { return clock_s(CLOCK_PROCESS_CPUTIME_ID); }

static void die(const char *what, rf_status st) {
  fprintf(stderr, "rf-speed-bench: %s: %s\n", what, rf_strerror(st));
  exit(1);
}

/* A u16 copy of a u8 volume (value * 257, so the full 16-bit range is used). */
static rf_volume *to_u16(const rf_volume *v8) {
  rf_volume_info in = *rf_volume_get_info(v8);
  in.dtype = RF_DTYPE_UINT16;
  rf_volume *v = NULL;
  rf_status st = rf_volume_create(&v, &in);
  if (st != RF_OK) die("u16 volume", st);
  size_t n = (size_t)in.dims[0] * (size_t)in.dims[1] * (size_t)in.dims[2];
  const uint8_t *s = rf_volume_cdata(v8);
  uint16_t *d = rf_volume_data(v);
  for (size_t i = 0; i < n; i++) d[i] = (uint16_t)(s[i] * 257u);
  return v;
}

static rf_volume *dataset(rf_dataset d, int n) {
  int64_t dims[3] = {n, n, n};
  rf_volume *v = NULL;
  rf_status st = rf_dataset_volume(d, dims, &v);
  if (st != RF_OK) die("data set", st);
  return v;
}

static rf_tf *make_tf(const char *spec, double lo, double hi, double step) {
  rf_tf *tf = NULL;
  char e[256];
  rf_status st = rf_tf_parse(spec, &tf, e, sizeof e);
  if (st != RF_OK) die(e, st);
  if (hi > lo) rf_tf_set_range(tf, lo, hi);
  rf_tf_prepare(tf, step);
  return tf;
}

static void settings(rf_render_settings *s, const rf_tf *tf, int side, int workers) {
  rf_render_settings_default(s);
  s->tf = tf;
  s->width = s->height = side;
  s->workers = workers;
  s->step = 0.5;
}

/* Best of reps renders of s over an shm built for s->workers. */
static result run(const rf_volume *vol, const rf_render_settings *s, int cell, int reps) {
  rf_shm *shm = NULL;
  rf_status st = rf_shm_create(&shm, vol, cell, s->workers, s->seed);
  if (st != RF_OK) die("shm", st);
  result r = {1e30, 1e30, 0, 0, 0};
  rf_provider **pv = calloc((size_t)s->workers, sizeof *pv);
  rf_shm_config *cfg = calloc((size_t)s->workers, sizeof *cfg);
  rf_worker_stats *pw = calloc((size_t)s->workers, sizeof *pw);
  rf_image *img = NULL;
  if (!pv || !cfg || !pw) die("bench", RF_ENOMEM);
  if ((st = rf_image_create(&img, s->width, s->height, s->frames)) != RF_OK) die("image", st);
  for (int i = 0; i < reps; i++) {
    for (int w = 0; w < s->workers; w++) {
      cfg[w] = (rf_shm_config){shm, w};
      if ((st = rf_provider_open(&pv[w], &rf_shm_methods, &cfg[w])) != RF_OK) die("open", st);
    }
    double t0 = now_s(), c0 = cpu_s();
    st = rf_render_threads(s, pv, img, pw);
    double t = now_s() - t0, c = cpu_s() - c0;
    if (st != RF_OK) die("render", st);
    if (c < r.cpu_s) r.cpu_s = c;
    if (t < r.best_s) {
      r.best_s = t;
      r.kernel_s = 0;
      r.samples = r.rays = 0;
      for (int w = 0; w < s->workers; w++) {
        r.kernel_s += pw[w].render_s;
        r.samples += pw[w].samples;
        r.rays += pw[w].rays;
      }
    }
    for (int w = 0; w < s->workers; w++) rf_provider_close(&pv[w]);
  }
  rf_image_close(&img);
  free(pv);
  free(cfg);
  free(pw);
  rf_shm_close(&shm);
  return r;
}

static int want(const bench_opts *o, const char *part) {
  return !o->only || strcmp(o->only, part) == 0;
}

/* The rays of one parallel view (the frames' direction) that sample the
 * grid's middle cell, positioned at their entry into it; their direction
 * record is *rd, which the caller keeps while it uses them. */
static int64_t cell_rays(const rf__ctx *x, const int tc[3], rf__raydir *rd, rf__ray *out,
                         int64_t cap) {
  const double d0[3] = {0.62, 0.37, 0.69};
  double n = sqrt(d0[0] * d0[0] + d0[1] * d0[1] + d0[2] * d0[2]), d[3], e1[3], e2[3], ctr[3];
  for (int a = 0; a < 3; a++) d[a] = d0[a] / n;
  /* e1 = d x z, e2 = d x e1: the view plane */
  e1[0] = d[1], e1[1] = -d[0], e1[2] = 0;
  n = sqrt(e1[0] * e1[0] + e1[1] * e1[1]);
  for (int a = 0; a < 3; a++) e1[a] /= n;
  e2[0] = d[1] * e1[2] - d[2] * e1[1], e2[1] = d[2] * e1[0] - d[0] * e1[2],
  e2[2] = d[0] * e1[1] - d[1] * e1[0];
  for (int a = 0; a < 3; a++) ctr[a] = ((double)tc[a] + 0.5) * x->cw[a];
  double half = x->cw[0] * 1.0, h = x->cw[0] / 64.0; /* a 128 x 128 grid of rays */
  int64_t m = 0;
  for (double u = -half; u < half && m < cap; u += h)
    for (double v = -half; v < half && m < cap; v += h) {
      double o[3];
      for (int a = 0; a < 3; a++) o[a] = ctr[a] + u * e1[a] + v * e2[a] - 4.0 * x->cw[a] * d[a];
      rf__ray r;
      if (!rf__ray_start(x, &r, rd, o, d) || !rf__ray_seek(x, &r)) continue;
      while (r.c[0] != tc[0] || r.c[1] != tc[1] || r.c[2] != tc[2])
        if (!rf__ray_step(x, &r) || !rf__ray_seek(x, &r)) break;
      if (r.c[0] == tc[0] && r.c[1] == tc[1] && r.c[2] == tc[2] && r.kend > r.k) out[m++] = r;
    }
  return m;
}

/* Msamples per CPU-second of rf__sample_rays over one cell's rays, the
 * cell packed as floats (native 0) or in the volume's type (native 1). */
static double kernel_alone(const rf_volume *vol, rf_tf *tf, int cell, int shading, int native) {
  rf_render_settings s;
  settings(&s, tf, 256, 1);
  s.shading = shading;
  rf__ctx x;
  memset(&x, 0, sizeof x);
  const rf_volume_info *in = rf_volume_get_info(vol);
  rf_status st = rf_grid_init(&x.g, in, cell);
  if (st == RF_OK) st = rf__ctx_init(&x, &s);
  if (st != RF_OK) die("kernel context", st);
  int tc[3] = {x.g.ncells[0] / 2, x.g.ncells[1] / 2, x.g.ncells[2] / 2};
  const rf_dtype ct = native ? in->dtype : RF_DTYPE_FLOAT32;
  void *data = malloc(x.g.cell_values * rf_dtype_size(ct));
  if (shading) x.grad = malloc(3 * x.g.cell_values * sizeof *x.grad);
  enum { CAP = 16384 };
  rf__ray *rays = malloc(CAP * sizeof *rays), *work = malloc(CAP * sizeof *work);
  rf__ray **ptr = malloc(CAP * sizeof *ptr);
  int *done = malloc(CAP * sizeof *done);
  if (!data || !rays || !work || !ptr || !done || (shading && !x.grad)) die("kernel", RF_ENOMEM);
  const int64_t mid = rf_grid_cell_id(&x.g, tc[0], tc[1], tc[2]);
  st = native ? rf_cell_extract_native(&x.g, in->dtype, rf_volume_cdata(vol), 0, in->dims[2], mid,
                                       data)
              : rf_cell_extract(&x.g, in->dtype, rf_volume_cdata(vol), 0, in->dims[2], mid, data);
  if (st != RF_OK) die("cell", st);
  const rf_cell_ref ref = rf__cell_packed(data, ct, x.g.cell_dim);
  rf__raydir rd;
  int64_t n = cell_rays(&x, tc, &rd, rays, CAP);
  uint64_t samples = 0;
  double t = 0;
  for (int rep = 0; t < 0.4 && rep < 100000; rep++) {
    memcpy(work, rays, (size_t)n * sizeof *work);
    for (int64_t i = 0; i < n; i++) ptr[i] = &work[i];
    double c0 = cpu_s();
    samples += rf__sample_rays(&x, &ref, ptr, n, done);
    t += cpu_s() - c0;
  }
  free(data);
  free(x.grad);
  free(rays);
  free(work);
  free(ptr);
  free(done);
  return 1e-6 * (double)samples / t;
}

static void bench_kernel(const bench_opts *o) {
  int n = 128;
  rf_volume *v8 = dataset(RF_DATASET_TRANSPARENT, n), *v16 = to_u16(v8);
  rf_tf *t8 = make_tf("transparent", 0, 0, 0.5), *t16 = make_tf("transparent", 0, 65535, 0.5);
  printf("\n## kernel: one worker, dense %d^3, 256^2, step 0.5, unshaded and shaded\n", n);
  printf("%-10s %-8s %12s %12s %16s %16s\n", "dtype", "shading", "samples", "render_s",
         "Msamples/s/core", "Msamples/cpu-s");
  for (int shade = 0; shade < 2; shade++)
    for (int d = 0; d < 2 && (o->shading < 0 || o->shading == shade); d++) {
      rf_render_settings s;
      settings(&s, d ? t16 : t8, 256, 1);
      s.shading = shade;
      result r = run(d ? v16 : v8, &s, o->cell, o->reps);
      printf("%-10s %-8s %12llu %12.4f %16.1f %16.1f\n", d ? "uint16" : "uint8",
             shade ? "on" : "off", (unsigned long long)r.samples, r.kernel_s,
             1e-6 * (double)r.samples / r.kernel_s, 1e-6 * (double)r.samples / r.cpu_s);
    }
  printf("\nkernel alone (rf__sample_rays on the rays of the middle cell, cell %d):\n", o->cell);
  printf("%-10s %-8s %16s %16s\n", "dtype", "shading", "float cells", "native cells");
  for (int shade = 0; shade < 2; shade++)
    for (int d = 0; d < 2 && (o->shading < 0 || o->shading == shade); d++) {
      double f = kernel_alone(d ? v16 : v8, d ? t16 : t8, o->cell, shade, 0);
      double nat = kernel_alone(d ? v16 : v8, d ? t16 : t8, o->cell, shade, 1);
      printf("%-10s %-8s %16.1f %16.1f\n", d ? "uint16" : "uint8", shade ? "on" : "off", f, nat);
    }
  rf_tf_close(&t8);
  rf_tf_close(&t16);
  rf_volume_close(&v8);
  rf_volume_close(&v16);
}

typedef struct frame_case {
  const char *name;
  rf_dataset data;
  const char *tf;
  int shading;
} frame_case;

static void bench_frames(const bench_opts *o) {
  static const frame_case cases[] = {
      {"dense", RF_DATASET_TRANSPARENT, "transparent", 0},
      {"sparse", RF_DATASET_SPHERES, "spheres", 0},
      {"early-term", RF_DATASET_TRANSPARENT, "ramp:0.1,0.3,0.9", 0},
      {"head-shaded", RF_DATASET_HEAD, "head", 1},
  };
  int n = o->quick ? 128 : 256;
  printf("\n## frames: %d^3 u8, 256^2, step 0.5, %d worker(s), one frame per render\n", n,
         o->workers);
  printf("%-12s %10s %10s %12s %12s %14s\n", "case", "frame_ms", "cpu_ms", "samples", "rays",
         "Msamples/s");
  for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
    if (o->frame_case && strcmp(o->frame_case, cases[i].name) != 0) continue;
    rf_volume *v = dataset(cases[i].data, n);
    int ranged = strncmp(cases[i].tf, "ramp:", 5) == 0;
    rf_tf *tf = make_tf(cases[i].tf, 0, ranged ? 255 : 0, 0.5);
    rf_render_settings s;
    settings(&s, tf, 256, o->workers);
    s.shading = cases[i].shading;
    result r = run(v, &s, o->cell, o->reps);
    printf("%-12s %10.1f %10.1f %12llu %12llu %14.1f\n", cases[i].name, 1e3 * r.best_s,
           1e3 * r.cpu_s, (unsigned long long)r.samples, (unsigned long long)r.rays,
           1e-6 * (double)r.samples / r.best_s);
    rf_tf_close(&tf);
    rf_volume_close(&v);
  }
}

static void bench_uni(const bench_opts *o) {
  static const int sizes[] = {128, 256, 384, 512};
  int nsizes = o->quick ? 2 : 4;
  printf("\n## uni: one worker, dense N^3 u8, N^2 image, step 0.5, cell %d, in memory\n", o->cell);
  printf("%-6s %12s %12s %10s %12s %14s\n", "N", "rayfront_s", "scanline_s", "rf/scan",
         "cpu rf/scan", "Msamples/s(rf)");
  for (int i = 0; i < nsizes; i++) {
    int n = sizes[i];
    rf_volume *v = dataset(RF_DATASET_TRANSPARENT, n);
    rf_tf *tf = make_tf("transparent", 0, 0, 0.5);
    rf_render_settings s;
    settings(&s, tf, n, 1);
    int reps = n >= 384 ? 1 : o->reps;
    result a = run(v, &s, o->cell, reps);
    s.traversal = RF_TRAVERSAL_SCANLINE;
    result b = run(v, &s, o->cell, reps);
    printf("%-6d %12.3f %12.3f %10.3f %12.3f %14.1f\n", n, a.best_s, b.best_s,
           a.best_s / b.best_s, a.cpu_s / b.cpu_s, 1e-6 * (double)a.samples / a.best_s);
    rf_tf_close(&tf);
    rf_volume_close(&v);
  }
}

static void bench_scaling(const bench_opts *o) {
  int n = o->quick ? 128 : 256;
  rf_volume *v = dataset(RF_DATASET_TRANSPARENT, n);
  rf_tf *tf = make_tf("transparent", 0, 0, 0.5);
  printf("\n## scaling: dense %d^3 u8, 256^2, step 0.5\n", n);
  printf("%-8s %10s %10s\n", "workers", "frame_ms", "speedup");
  double t1 = 0;
  for (int w = 1; w <= 2; w++) {
    rf_render_settings s;
    settings(&s, tf, 256, w);
    result r = run(v, &s, o->cell, o->reps);
    if (w == 1) t1 = r.best_s;
    printf("%-8d %10.1f %10.2f\n", w, 1e3 * r.best_s, t1 / r.best_s);
  }
  rf_tf_close(&tf);
  rf_volume_close(&v);
}

int main(int argc, char **argv) {
  bench_opts o = {0, 3, 2, 16, -1, NULL, NULL};
  for (int i = 1; i < argc; i++) {
    if (strcmp(argv[i], "--quick") == 0) o.quick = 1;
    else if (strncmp(argv[i], "--reps=", 7) == 0) o.reps = atoi(argv[i] + 7);
    else if (strncmp(argv[i], "--workers=", 10) == 0) o.workers = atoi(argv[i] + 10);
    else if (strncmp(argv[i], "--cell=", 7) == 0) o.cell = atoi(argv[i] + 7);
    else if (strcmp(argv[i], "--shading=off") == 0) o.shading = 0;
    else if (strcmp(argv[i], "--shading=on") == 0) o.shading = 1;
    else if (strncmp(argv[i], "--only=", 7) == 0) o.only = argv[i] + 7;
    else if (strncmp(argv[i], "--case=", 7) == 0) o.frame_case = argv[i] + 7;
    else {
      fprintf(stderr, "usage: rf-speed-bench [--quick] [--reps=R] [--workers=N] "
                      "[--cell=E] [--shading=on|off] [--only=kernel|frames|uni|scaling] "
                      "[--case=NAME]\n");
      return 2;
    }
  }
  if (o.reps < 1) o.reps = 1;
  if (o.workers < 1) o.workers = 1;
  if (o.cell < 2) o.cell = RF_DEFAULT_CELL;
  if (want(&o, "kernel")) bench_kernel(&o);
  if (want(&o, "frames")) bench_frames(&o);
  if (want(&o, "uni")) bench_uni(&o);
  if (want(&o, "scaling")) bench_scaling(&o);
  return 0;
}
