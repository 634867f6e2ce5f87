/* The sampling kernel's paths agree to the bit: rays advanced RF__LANES at a
 * time in lockstep (rf__sample_lanes) and a cell's whole batch of rays
 * (rf__sample_rays, as the ray-front serves a cell, through every variant
 * of the kernel table this CPU supports) end with exactly the colour,
 * sample index and termination of the one-ray kernel (rf__sample_cell, as
 * the baselines use it), shaded or not, through zero-opacity stretches,
 * early termination, and NaN / infinite voxels, whatever the cell's layout:
 * float cells, cells in the volume's own type, and views into one padded
 * array of the volume (the shm back-end's) all give the bits of the float
 * cell through the one-ray kernel. The fixed-point sample
 * position stepped sample by sample is the one computed afresh for every
 * k. And RF_KERNEL picks the variant, falling back visibly. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include "engine.h"
#include "rf_test_util.h"

#define MAXV 4096 /* cell visits collected */

typedef struct kfix {
  rf_volume *vol;
  rf_tf *tf;
  rf_render_settings s;
  rf__ctx x;
  float *cells; /* every cell, stored as floats */
  void *native; /* every cell, packed in the volume's type */
  rf__padded pad; /* the volume padded: every cell a view */
} kfix;

enum { LAYOUTS = 3 }; /* float packed, native packed, padded view */
static rf_cell_ref kfix_cell(const kfix *k, int64_t c, int layout) {
  const rf_grid *g = &k->x.g;
  const rf_dtype t = rf_volume_get_info(k->vol)->dtype;
  if (layout == 0) return rf__cell_packed(k->cells + (size_t)c * g->cell_values, RF_DTYPE_FLOAT32,
                                          g->cell_dim);
  if (layout == 1)
    return rf__cell_packed((const char *)k->native + (size_t)c * g->cell_values * rf_dtype_size(t),
                           t, g->cell_dim);
  return rf__padded_cell(&k->pad, g, c);
}

static void kfix_open(kfix *k, rf_dtype dt, int cell, int shading, float thr, int poison) {
  memset(k, 0, sizeof *k);
  k->vol = rft_volume(21, 19, 23, dt, 0.8);
  assert_non_null(k->vol);
  const rf_volume_info *in = rf_volume_get_info(k->vol);
  if (poison) { /* NaN and infinities in the float volume */
    float *v = rf_volume_data(k->vol);
    for (size_t i = 0; i < (size_t)21 * 19 * 23; i += 97) v[i] = (i / 97) % 2 ? NAN : INFINITY;
  }
  assert_int_equal(rf_tf_parse("ramp:0.3,0.7,0.8", &k->tf, NULL, 0), RF_OK);
  double hi = dt == RF_DTYPE_UINT8 ? 255 : dt == RF_DTYPE_UINT16 ? 51000 : 1;
  rf_tf_set_range(k->tf, 0, hi);
  assert_int_equal(rf_tf_prepare(k->tf, 0.4), RF_OK);
  rf_render_settings_default(&k->s);
  k->s.tf = k->tf;
  k->s.step = 0.4;
  k->s.shading = shading;
  k->s.opacity_threshold = thr;
  rf__ctx *x = &k->x;
  assert_int_equal(rf_grid_init(&x->g, in, cell), RF_OK);
  x->s = &k->s;
  x->dt = k->s.step;
  for (int a = 0; a < 3; a++) {
    x->cw[a] = (double)cell * in->spacing[a];
    x->inv_cw[a] = 1.0 / x->cw[a];
    x->inv_sp[a] = 1.0 / in->spacing[a];
    x->box[a] = (double)in->dims[a] * in->spacing[a];
  }
  x->tf_tab = rf_tf_table(k->tf);
  rf_tf_scale(k->tf, &x->tf_lo, &x->tf_inv);
  x->light_ka = 0.25f;
  x->light_kd = 0.75f;
  x->light_ks = 0.35f;
  x->light_shine = 24.0f;
  size_t cv = x->g.cell_values;
  if (shading) x->grad = malloc(3 * cv * sizeof *x->grad); /* the shaded lanes' field */
  k->cells = malloc((size_t)x->g.cells_total * cv * sizeof(float));
  const size_t vs = rf_dtype_size(in->dtype);
  k->native = malloc((size_t)x->g.cells_total * cv * vs);
  for (int64_t c = 0; c < x->g.cells_total; c++) {
    assert_int_equal(rf_cell_extract(&x->g, in->dtype, rf_volume_cdata(k->vol), 0, in->dims[2],
                                      c, k->cells + (size_t)c * cv),
                     RF_OK);
    assert_int_equal(rf_cell_extract_native(&x->g, in->dtype, rf_volume_cdata(k->vol), 0,
                                             in->dims[2], c, (char *)k->native + (size_t)c * cv * vs),
                     RF_OK);
  }
  assert_int_equal(rf__padded_init(&k->pad, &x->g, in->dtype), RF_OK);
  rf__padded_put(&k->pad, &x->g, rf_volume_cdata(k->vol), 0, in->dims[2]);
  rf__padded_finish(&k->pad, &x->g);
  /* the three layouts hold the same values */
  float *tmp = malloc(cv * sizeof *tmp);
  for (int64_t c = 0; c < x->g.cells_total; c++)
    for (int l = 1; l < LAYOUTS; l++) {
      rf_cell_ref r = kfix_cell(k, c, l);
      rf__cell_to_float(&r, x->g.cell_dim, tmp);
      assert_memory_equal(tmp, k->cells + (size_t)c * cv, cv * sizeof *tmp);
    }
  free(tmp);
}

static void kfix_close(kfix *k) {
  free(k->x.grad);
  free(k->cells);
  free(k->native);
  rf__padded_free(&k->pad);
  rf_tf_close(&k->tf);
  rf_volume_close(&k->vol);
}

/* Random rays through the box; every cell visit's state, with a random
 * partial colour, grouped by cell. The rays' directions live here, one
 * record per ray, for as long as the test runs (a visit points at its
 * ray's). */
static rf__raydir ray_dirs[MAXV];

static int collect(const kfix *k, rf__ray *v, uint64_t *rng) {
  const rf__ctx *x = &k->x;
  int n = 0, nd = 0;
  while (n < MAXV) {
    double o[3], d[3], n2 = 0;
    for (int a = 0; a < 3; a++) {
      o[a] = x->box[a] * (double)(rf__splitmix64(rng) % 1000) / 1000.0;
      d[a] = (double)(rf__splitmix64(rng) % 2001) / 1000.0 - 1.0;
      n2 += d[a] * d[a];
    }
    if (n2 < 1e-6) continue;
    for (int a = 0; a < 3; a++) {
      d[a] /= sqrt(n2);
      o[a] -= 40.0 * d[a]; /* start outside, aim through the point */
    }
    rf__ray r;
    if (!rf__ray_start(x, &r, &ray_dirs[nd], o, d) || !rf__ray_seek(x, &r)) continue;
    nd++; /* n grows by one at least, so nd stays below MAXV */
    do {
      v[n] = r;
      for (int c = 0; c < 3; c++) v[n].rgba[c] = (float)(rf__splitmix64(rng) % 300) / 1000.0f;
      v[n].rgba[3] = (float)(rf__splitmix64(rng) % 200) / 1000.0f;
      n++;
    } while (n < MAXV && rf__ray_step(x, &r) && rf__ray_seek(x, &r));
  }
  return n;
}

static void same_ray(const rf__ray *a, const rf__ray *b, int done_a, int done_b) {
  assert_int_equal(a->k, b->k);
  assert_int_equal(done_a, done_b);
  assert_memory_equal(a->rgba, b->rgba, sizeof a->rgba);
}

static int supported_kernels(void) {
  int n = 0;
  for (int v = 0; v < rf__kernel_count(); v++) n += rf__kernel_at(v)->supported();
  return n;
}

/* Serve the visits of one cell as rayfront.c does, and each alone, in
 * every layout, against the one-ray kernel on the float cell. */
static void check_layout(const kfix *k, const rf__ray *visits, int nv, int64_t cell,
                         const rf__ray *one, const int *done1, uint64_t s1, int layout);
static void check_cell(const kfix *k, const rf__ray *visits, int nv, int64_t cell) {
  const rf__ctx *x = &k->x;
  const rf_cell_ref ref = kfix_cell(k, cell, 0);
  rf__ray *one = malloc((size_t)nv * sizeof *one);
  int *done1 = calloc((size_t)nv, sizeof *done1);
  memcpy(one, visits, (size_t)nv * sizeof *one);
  uint64_t s1 = 0;
  for (int i = 0; i < nv; i++) s1 += rf__sample_cell(x, &ref, &one[i], &done1[i]);
  for (int l = 0; l < LAYOUTS; l++) check_layout(k, visits, nv, cell, one, done1, s1, l);
  free(one);
  free(done1);
}

static void check_layout(const kfix *k, const rf__ray *visits, int nv, int64_t cell,
                         const rf__ray *one, const int *done1, uint64_t s1, int layout) {
  const rf__ctx *x = &k->x;
  const rf_cell_ref cref = kfix_cell(k, cell, layout), *data = &cref;
  rf__ray *lan = malloc((size_t)nv * sizeof *lan), *own = malloc((size_t)nv * sizeof *own);
  int *donel = calloc((size_t)nv, sizeof *donel), *doneo = calloc((size_t)nv, sizeof *doneo);
  memcpy(lan, visits, (size_t)nv * sizeof *lan);
  memcpy(own, visits, (size_t)nv * sizeof *own);
  uint64_t sl = 0, so = 0;
  for (int i = 0; i < nv; i++) so += rf__sample_cell(x, data, &own[i], &doneo[i]);
  for (int i = 0; i < nv; i++) same_ray(&own[i], &one[i], doneo[i], done1[i]);
  assert_int_equal(so, s1);
  int next = 0, nl = 0, idx[RF__LANES], d[RF__LANES];
  rf__ray *lane[RF__LANES];
  for (;;) {
    for (; nl < RF__LANES && next < nv; nl++, next++) {
      idx[nl] = next;
      lane[nl] = &lan[next];
    }
    if (nl < RF__LANES) break;
    sl += rf__sample_lanes(x, data, lane, d);
    for (int l = RF__LANES - 1; l >= 0; l--) {
      if (!d[l] && lane[l]->k < lane[l]->kend) continue;
      donel[idx[l]] = d[l];
      nl--;
      idx[l] = idx[nl];
      lane[l] = lane[nl];
    }
  }
  for (int l = 0; l < nl; l++) sl += rf__sample_cell(x, data, lane[l], &donel[idx[l]]);
  for (int i = 0; i < nv; i++) same_ray(&lan[i], &one[i], donel[i], done1[i]);
  assert_int_equal(s1, sl);
  /* The whole batch at once, as serve_cell hands it over, through each
   * variant the CPU can run. */
  rf__ray *bat = malloc((size_t)nv * sizeof *bat), **ptr = malloc((size_t)nv * sizeof *ptr);
  int *doneb = malloc((size_t)nv * sizeof *doneb);
  int ran = 0;
  for (int v = 0; v < rf__kernel_count(); v++) {
    rf__ctx xv = *x;
    xv.kern = rf__kernel_at(v);
    if (!xv.kern->supported()) continue;
    memcpy(bat, visits, (size_t)nv * sizeof *bat);
    memset(doneb, 0, (size_t)nv * sizeof *doneb);
    for (int i = 0; i < nv; i++) ptr[i] = &bat[i];
    assert_int_equal(rf__sample_rays(&xv, data, ptr, nv, doneb), s1);
    for (int i = 0; i < nv; i++) {
      same_ray(&bat[i], &one[i], doneb[i], done1[i]);
      assert_true(doneb[i] || bat[i].k == bat[i].kend); /* left the cell or terminated */
    }
    ran++;
  }
  assert_true(ran >= 1 && ran == supported_kernels());
  free(bat);
  free(ptr);
  free(doneb);
  free(lan);
  free(own);
  free(donel);
  free(doneo);
}

static void lanes_match(rf_dtype dt, int cell, int shading, float thr, int poison) {
  kfix k;
  kfix_open(&k, dt, cell, shading, thr, poison);
  rf__ray *v = malloc(MAXV * sizeof *v), *mine = malloc(MAXV * sizeof *mine);
  uint64_t rng = 99 + (uint64_t)cell;
  int n = collect(&k, v, &rng), groups = 0, terminated = 0;
  for (int64_t c = 0; c < k.x.g.cells_total; c++) {
    int m = 0;
    for (int i = 0; i < n; i++)
      if (rf__ray_cell(&k.x, &v[i]) == c) mine[m++] = v[i];
    if (m == 0) continue;
    check_cell(&k, mine, m, c);
    groups++;
    for (int i = 0; i < m; i++) {
      int done;
      rf__ray r = mine[i];
      rf_cell_ref ref = kfix_cell(&k, c, 0);
      rf__sample_cell(&k.x, &ref, &r, &done);
      terminated += done;
    }
  }
  assert_true(groups > 4);
  if (thr < 0.5f) assert_true(terminated > 0); /* termination was exercised */
  free(v);
  free(mine);
  kfix_close(&k);
}

/* A cell too large for the pmaddwd corner offsets (D^2 >= 2^15: the scalar
 * offsets), the whole volume in one cell. */
static void test_lanes_big_cell(void **state) {
  (void)state;
  kfix k;
  kfix_open(&k, RF_DTYPE_UINT16, 180, 0, 0.5f, 0);
  assert_true((long)k.x.g.cell_dim * k.x.g.cell_dim >= 32768 && k.x.g.cells_total == 1);
  rf__ray *v = malloc(MAXV * sizeof *v);
  uint64_t rng = 11;
  int n = collect(&k, v, &rng);
  check_cell(&k, v, n, 0);
  free(v);
  kfix_close(&k);
}

static void test_lanes_unshaded(void **state) {
  (void)state;
  lanes_match(RF_DTYPE_UINT8, 8, 0, 0.99f, 0);
  lanes_match(RF_DTYPE_UINT16, 5, 0, 0.3f, 0);
}

static void test_lanes_shaded(void **state) {
  (void)state;
  lanes_match(RF_DTYPE_UINT8, 6, 1, 0.99f, 0);
  lanes_match(RF_DTYPE_INT16, 8, 1, 0.35f, 0);
}

/* The light sweep's batch (rf__light_rays) through every variant and layout
 * ends each light ray with the transmittance, sample index and termination
 * of rf__light_span on the float cell. */
static int check_light(const kfix *k, const rf__ray *visits, int nv, int64_t cell, uint64_t *rng) {
  const rf__ctx *x = &k->x;
  size_t bytes = (size_t)nv * sizeof(rf__ray);
  rf__ray *start = malloc(bytes), *ref = malloc(bytes), *got = malloc(bytes);
  rf__ray **ptr = malloc((size_t)nv * sizeof *ptr);
  int *dref = calloc((size_t)nv, sizeof *dref), *dgot = calloc((size_t)nv, sizeof *dgot);
  memcpy(start, visits, bytes);
  for (int i = 0; i < nv; i++) /* a transmittance left, every fourth nearly spent */
    start[i].rgba[0] = i % 4 ? (float)(1 + rf__splitmix64(rng) % 1000) / 1000.0f
                             : RF__LIGHT_ZERO * (1.0f + (float)(rf__splitmix64(rng) % 100) / 50.0f);
  memcpy(ref, start, bytes);
  const rf_cell_ref fc = kfix_cell(k, cell, 0);
  uint64_t s0 = 0;
  int spent = 0;
  for (int i = 0; i < nv; i++) {
    s0 += rf__light_span(x, &fc, &ref[i], &dref[i]);
    spent += dref[i];
  }
  int ran = 0;
  for (int layout = 0; layout < LAYOUTS; layout++)
    for (int v = 0; v < rf__kernel_count(); v++) {
      rf__ctx xv = *x;
      xv.kern = rf__kernel_at(v);
      if (!xv.kern->supported()) continue;
      const rf_cell_ref cr = kfix_cell(k, cell, layout);
      memcpy(got, start, bytes);
      for (int i = 0; i < nv; i++) ptr[i] = &got[i];
      memset(dgot, 0, (size_t)nv * sizeof *dgot);
      assert_int_equal(rf__light_rays(&xv, &cr, ptr, nv, dgot), s0);
      for (int i = 0; i < nv; i++) {
        assert_int_equal(got[i].k, ref[i].k);
        assert_int_equal(dgot[i], dref[i]);
        assert_memory_equal(&got[i].rgba[0], &ref[i].rgba[0], sizeof(float));
      }
      ran++;
    }
  assert_int_equal(ran, LAYOUTS * supported_kernels());
  free(start);
  free(ref);
  free(got);
  free(ptr);
  free(dref);
  free(dgot);
  return spent;
}

/* The directional light (shade_lit, and the emission times the shadow when
 * unshaded) through every variant: a random light grid, its transmittance
 * interpolated per opaque sample; the half vector per ray (perspective) and
 * per frame (parallel, x->half). */
static void lit_match(rf_dtype dt, int cell, int shading, int shadows, int per_frame) {
  kfix k;
  kfix_open(&k, dt, cell, shading, 0.95f, 0);
  rf__ctx *x = &k.x;
  x->lit = 1;
  const double L[3] = {0.48, -0.6, 0.64};
  for (int a = 0; a < 3; a++) {
    x->light_dir[a] = L[a];
    x->light_f[a] = (float)L[a];
  }
  x->lres = 3;
  x->lres_inv = 1.0f / 3.0f;
  int64_t nn = 1;
  for (int a = 0; a < 3; a++) {
    x->ln[a] = (x->g.dims[a] - 1 + x->lres - 1) / x->lres + 1;
    nn *= x->ln[a];
  }
  uint16_t *grid = malloc((size_t)nn * sizeof *grid);
  uint64_t rng = 7;
  for (int64_t i = 0; i < nn; i++) grid[i] = (uint16_t)(rf__splitmix64(&rng) % 65536);
  x->lgrid = shadows ? grid : NULL;
  float half[3] = {0, 0, 0};
  if (per_frame) { /* every collected ray is frame 0: one half vector */
    const double d[3] = {0.3, 0.5, -0.81};
    rf__light_half(x, d, half);
    x->half = half;
  }
  rf__ray *v = malloc(MAXV * sizeof *v), *mine = malloc(MAXV * sizeof *mine);
  int n = collect(&k, v, &rng), groups = 0, spent = 0;
  for (int i = 0; i < n; i++) v[i].frame = 0;
  for (int64_t c = 0; c < x->g.cells_total; c++) {
    int m = 0;
    for (int i = 0; i < n; i++)
      if (rf__ray_cell(x, &v[i]) == c) mine[m++] = v[i];
    if (m == 0) continue;
    check_cell(&k, mine, m, c);
    spent += check_light(&k, mine, m, c, &rng);
    groups++;
  }
  assert_true(groups > 4);
  assert_true(spent > 0); /* light rays were stopped at RF__LIGHT_ZERO */
  x->half = NULL;
  x->lgrid = NULL;
  free(grid);
  free(v);
  free(mine);
  kfix_close(&k);
}

static void test_lanes_lit(void **state) {
  (void)state;
  lit_match(RF_DTYPE_UINT8, 6, 1, 1, 0);
  lit_match(RF_DTYPE_UINT16, 8, 1, 1, 1);
  lit_match(RF_DTYPE_INT16, 7, 1, 0, 1); /* the light without shadows */
  lit_match(RF_DTYPE_UINT8, 8, 0, 1, 0); /* unshaded: emission times the shadow */
  lit_match(RF_DTYPE_FLOAT32, 5, 0, 1, 1);
}

static void test_lanes_nan_inf(void **state) {
  (void)state;
  lanes_match(RF_DTYPE_FLOAT32, 7, 0, 0.4f, 1);
  lanes_match(RF_DTYPE_FLOAT32, 7, 1, 0.4f, 1);
}

/* rf__steps_up / rf__steps_down are ceil(n / d) and floor(n / d) exactly,
 * with inv = 1 / d as rf__ray_dir rounds it: at and beside multiples of d,
 * for steps from 1 to beyond a voxel, and for bounds up to 2^40 (a cell's
 * span is far shorter). */
static void test_steps_exact(void **state) {
  (void)state;
  const uint64_t ds[] = {1, 2, 3, 7, 1000003, 0x7fffffffu, 0x80000000u, 0x80000001u,
                         0x123456789ull, 3ull << 32, (1ull << 34) - 5};
  uint64_t seed = 12345;
  for (size_t i = 0; i < sizeof ds / sizeof ds[0]; i++) {
    const uint64_t d = ds[i];
    const double inv = 1.0 / (double)d;
    for (int t = 0; t < 4000; t++) {
      seed = seed * 6364136223846793005ull + 1442695040888963407ull;
      uint64_t n;
      if (t < 3000) { /* near a multiple q d */
        const uint64_t q = (seed >> 20) % 4096;
        n = q * d + (uint64_t)((int)(seed >> 8 & 7) - 3);
        if (n > (1ull << 40)) n = q * d;
      } else {
        n = (seed >> 24) & ((1ull << 40) - 1);
      }
      assert_int_equal(rf__steps_up(n, d, inv), (int64_t)((n + d - 1) / d));
      assert_int_equal(rf__steps_down(n, d, inv), (int64_t)(n / d));
    }
    assert_int_equal(rf__steps_up(0, d, inv), 0);
    assert_int_equal(rf__steps_down(0, d, inv), 0);
  }
}

/* Stepping the fixed-point position is computing it afresh. */
static void test_fixed_point_exact(void **state) {
  (void)state;
  kfix k;
  kfix_open(&k, RF_DTYPE_UINT8, 8, 0, 0.99f, 0);
  rf__ray *v = malloc(MAXV * sizeof *v);
  uint64_t rng = 5;
  int n = collect(&k, v, &rng);
  for (int i = 0; i < n; i += 7) {
    uint64_t u[3];
    for (int a = 0; a < 3; a++) u[a] = rf__fix_at(&v[i], a, v[i].k);
    for (int32_t kk = v[i].k; kk < v[i].kend; kk++) {
      int64_t idx[3];
      float f[3];
      rf__sample_coords(&k.x, &v[i], kk, idx, f);
      for (int a = 0; a < 3; a++) {
        assert_int_equal(idx[a], rf__fix_corner(u[a]) - RF__FIX_BIAS);
        assert_true(f[a] == rf__fix_frac(u[a]) && f[a] >= 0.0f && f[a] < 1.0f);
        /* within 1e-6 voxel of the double-precision position */
        double p = (v[i].o[a] + (double)kk * k.x.dt * v[i].dir->d[a]) * k.x.inv_sp[a] - 0.5;
        assert_true(fabs((double)idx[a] + (double)f[a] - p) < 1e-6);
        u[a] += (uint64_t)v[i].dir->du[a];
      }
    }
  }
  free(v);
  kfix_close(&k);
}

/* The table: the portable variant first, runnable anywhere; names unique;
 * on x86 with GCC/Clang the SSE2, AVX2 and AVX-512 builds are in it, each
 * supported exactly when the CPU has its extensions. */
static void test_kernel_table(void **state) {
  (void)state;
  int n = rf__kernel_count();
  assert_true(n >= 1);
  assert_string_equal(rf__kernel_at(0)->name, "scalar");
  assert_true(rf__kernel_at(0)->supported());
  assert_null(rf__kernel_at(-1));
  assert_null(rf__kernel_at(n));
  for (int i = 0; i < n; i++)
    for (int j = i + 1; j < n; j++)
      assert_true(strcmp(rf__kernel_at(i)->name, rf__kernel_at(j)->name) != 0);
#if defined(__GNUC__) && defined(__x86_64__)
  int ok = 0;
  assert_string_equal(rf__kernel_pick("sse2", &ok)->name, "sse2");
  assert_int_equal(ok, 1);
  assert_string_equal(rf__kernel_at(n - 2)->name, "avx2");
  assert_int_equal(rf__kernel_at(n - 2)->supported(), __builtin_cpu_supports("avx2") != 0);
  assert_string_equal(rf__kernel_at(n - 1)->name, "avx512");
  assert_int_equal(rf__kernel_at(n - 1)->supported(),
                   __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512vl") &&
                       __builtin_cpu_supports("avx512bw") && __builtin_cpu_supports("avx512dq"));
#endif
}

/* RF_KERNEL: auto (unset, empty) is the last supported variant; a variant's
 * name forces it; an unknown name or one the CPU cannot run falls back to
 * auto and says so; rf__ctx_init takes its choice. */
static void test_kernel_select(void **state) {
  (void)state;
  const char *env = getenv("RF_KERNEL");
  char *saved = env ? strdup(env) : NULL;
  int ok = -1, n = rf__kernel_count();
  const rf__kernel *best = rf__kernel_pick(NULL, &ok);
  assert_int_equal(ok, 1);
  assert_true(best->supported());
  int bi = -1;
  for (int i = 0; i < n; i++)
    if (rf__kernel_at(i) == best) bi = i;
  assert_true(bi >= 0);
  for (int i = bi + 1; i < n; i++) assert_false(rf__kernel_at(i)->supported());
  ok = -1;
  assert_ptr_equal(rf__kernel_pick("auto", &ok), best);
  assert_int_equal(ok, 1);
  ok = -1;
  assert_ptr_equal(rf__kernel_pick("", &ok), best);
  assert_int_equal(ok, 1);
  for (int i = 0; i < n; i++) {
    const rf__kernel *v = rf__kernel_at(i);
    ok = -1;
    assert_ptr_equal(rf__kernel_pick(v->name, &ok), v->supported() ? v : best);
    assert_int_equal(ok, v->supported());
  }
  const char *bad[] = {"bogus", "avx1024", "SSE2", "scalar "};
  for (int i = 0; i < 4; i++) {
    ok = -1;
    assert_ptr_equal(rf__kernel_pick(bad[i], &ok), best);
    assert_int_equal(ok, 0);
  }
  assert_ptr_equal(rf__kernel_pick("bogus", NULL), best);
  kfix k;
  kfix_open(&k, RF_DTYPE_UINT8, 8, 0, 0.99f, 0);
  assert_int_equal(setenv("RF_KERNEL", "scalar", 1), 0);
  ok = -1;
  assert_ptr_equal(rf__kernel_select(&ok), rf__kernel_at(0));
  assert_int_equal(ok, 1);
  assert_int_equal(rf__ctx_init(&k.x, &k.s), RF_OK);
  assert_ptr_equal(k.x.kern, rf__kernel_at(0));
  assert_int_equal(setenv("RF_KERNEL", "nonsense", 1), 0);
  ok = -1;
  assert_ptr_equal(rf__kernel_select(&ok), best);
  assert_int_equal(ok, 0);
  assert_int_equal(unsetenv("RF_KERNEL"), 0);
  ok = -1;
  assert_ptr_equal(rf__kernel_select(&ok), best);
  assert_int_equal(ok, 1);
  assert_int_equal(rf__ctx_init(&k.x, &k.s), RF_OK);
  assert_ptr_equal(k.x.kern, best);
  kfix_close(&k);
  if (saved) assert_int_equal(setenv("RF_KERNEL", saved, 1), 0);
  free(saved);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_lanes_unshaded),
      cmocka_unit_test(test_lanes_shaded),
      cmocka_unit_test(test_lanes_nan_inf),
      cmocka_unit_test(test_lanes_lit),
      cmocka_unit_test(test_lanes_big_cell),
      cmocka_unit_test(test_fixed_point_exact),
      cmocka_unit_test(test_steps_exact),
      cmocka_unit_test(test_kernel_table),
      cmocka_unit_test(test_kernel_select),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
