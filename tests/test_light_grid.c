/* The light grid's values against the transmittance computed by hand
 * (docs/design.md, "The light grid"). In a homogeneous volume every sample
 * has the same opacity a, so the full march from a node towards the light
 * gives T = (1 - a)^n, n the samples k >= 1 of that ray inside the box,
 * counted here from the ray's own box clip. The grid is built the way the
 * engine and the reference build it: each node's segment (rf__light_start,
 * its samples counted from the capped ray) then the planes combined
 * (rf__light_combine). Checked:
 * - a light along an axis, planes a whole number of steps apart: every node
 *   within one 16-bit step of (1 - a)^n;
 * - oblique lights, odd sizes, anisotropic spacing: |T - (1 - a)^n| <= 0.08
 *   wherever the node's ray and its upstream point stay a light-grid
 *   spacing inside the box, and <= 0.3 everywhere. The error is the
 *   planes' bilinear read of T where T changes fast across them (the light
 *   entering through a side face), compounded plane after plane; the
 *   measured worst cases are 0.061 and 0.276;
 * - the segments are short: no segment takes more than
 *   ceil(ltq / dt) samples;
 * - an eye sample reads the grid where its world position falls: at light
 *   level L the grid is level L's (spacing from rf_level_info, nodes R / 2^L
 *   of its voxels apart), checked against a grid holding a linear function
 *   of the node, which trilinear reading reproduces. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include "engine.h"
#include "rayfront/store.h"
#include "rf_test_util.h"

typedef struct lfix {
  rf_tf *tf;
  rf_render_settings s;
  rf__ctx x;
  float alpha;
} lfix;

static void lfix_open(lfix *f, const int64_t dims[3], const double sp[3], int res, double step,
                      double az, double el) {
  memset(f, 0, sizeof *f);
  rf_volume_info in = {{dims[0], dims[1], dims[2]}, {sp[0], sp[1], sp[2]}, RF_DTYPE_UINT8};
  assert_int_equal(rf_tf_parse("ramp:0,1,0.02", &f->tf, NULL, 0), RF_OK);
  rf_tf_set_range(f->tf, 0, 255);
  assert_int_equal(rf_tf_prepare(f->tf, step), RF_OK);
  rf_render_settings_default(&f->s);
  f->s.tf = f->tf;
  f->s.step = step;
  f->s.light = f->s.shadows = 1;
  f->s.light_azimuth = az;
  f->s.light_elevation = el;
  f->s.shadow_res = res;
  assert_int_equal(rf_grid_init(&f->x.g, &in, 8), RF_OK);
  assert_int_equal(rf__ctx_init(&f->x, &f->s), RF_OK);
  f->alpha = rf__tf_alpha(&f->x, 128.0f); /* every sample's opacity */
  assert_true(f->alpha > 0.001f && f->alpha < 0.05f);
}

static void lfix_close(lfix *f) {
  free(f->x.half);
  rf_tf_close(&f->tf);
}

/* The full march's sample count from node at o: k >= 1 with k dt in the
 * box [t0, t1), by slab clipping. */
static int64_t full_count(const rf__ctx *x, const double o[3]) {
  double lo = 0.0, hi = 1e300;
  for (int a = 0; a < 3; a++) {
    double d = x->light_dir[a];
    if (d == 0.0) {
      if (o[a] < 0.0 || o[a] > x->box[a]) return 0;
      continue;
    }
    double ta = (0.0 - o[a]) / d, tb = (x->box[a] - o[a]) / d;
    if (ta > tb) {
      double t = ta;
      ta = tb;
      tb = t;
    }
    if (ta > lo) lo = ta;
    if (tb < hi) hi = tb;
  }
  if (!(lo < hi)) return 0;
  int64_t k0 = (int64_t)ceil(lo / x->dt), k1 = (int64_t)ceil(hi / x->dt);
  if (k0 < 1) k0 = 1;
  return k1 > k0 ? k1 - k0 : 0;
}

/* Whether node's ray and its upstream point stay `margin` voxels inside the
 * box for the first segment (away from the faces the bilinear read mixes
 * in). */
static int interior(const rf__ctx *x, const int64_t node[3], double margin) {
  double v[3];
  if (!rf__light_upstream(x, node, v)) return 0;
  for (int a = 0; a < 3; a++) {
    double p = (double)(node[a] * x->lres);
    double lo = p < v[a] ? p : v[a], hi = p < v[a] ? v[a] : p;
    if (lo < margin - 0.5 || hi > (double)x->g.dims[a] - 0.5 - margin) return 0;
  }
  return 1;
}

/* Build the grid from the segments, check it; returns the worst |T - (1 -
 * a)^n| over the interior nodes (exact: every node within one 16-bit
 * step). */
static double check_grid(const lfix *f, int exact) {
  const rf__ctx *x = &f->x;
  const int64_t nn = x->ln[0] * x->ln[1] * x->ln[2];
  float *T = malloc((size_t)nn * sizeof *T);
  uint16_t *grid = malloc((size_t)nn * sizeof *grid);
  assert_non_null(T);
  assert_non_null(grid);
  rf__raydir rd;
  rf__ray_dir(x, x->light_dir, &rd);
  const int32_t longest = (int32_t)ceil(x->ltq / x->dt);
  int64_t id = 0, node[3];
  for (node[2] = 0; node[2] < x->ln[2]; node[2]++)
    for (node[1] = 0; node[1] < x->ln[1]; node[1]++)
      for (node[0] = 0; node[0] < x->ln[0]; node[0]++, id++) {
        rf__ray r;
        float t = 1.0f;
        double v[3];
        if (rf__light_start(x, &rd, node, &r)) {
          int32_t n = rf__kb(x, r.texit) - r.k;
          if (rf__light_upstream(x, node, v)) assert_true(n <= longest);
          for (int32_t k = 0; k < n; k++) t *= 1.0f - f->alpha;
        }
        T[id] = t;
      }
  rf__light_combine(x, T, grid);
  double worst = 0.0, all = 0.0;
  id = 0;
  for (node[2] = 0; node[2] < x->ln[2]; node[2]++)
    for (node[1] = 0; node[1] < x->ln[1]; node[1]++)
      for (node[0] = 0; node[0] < x->ln[0]; node[0]++, id++) {
        double o[3];
        for (int a = 0; a < 3; a++) o[a] = ((double)(node[a] * x->lres) + 0.5) * x->g.spacing[a];
        int64_t n = full_count(x, o);
        double want = pow(1.0 - (double)f->alpha, (double)n);
        if (exact) {
          double q = want * 65535.0;
          if (fabs((double)grid[id] - q) > 1.0)
            fail_msg("node %lld %lld %lld: %u, want %.2f (n %lld)", (long long)node[0],
                     (long long)node[1], (long long)node[2], grid[id], q, (long long)n);
          continue;
        }
        double dev = fabs((double)grid[id] / 65535.0 - want);
        if (dev > all) all = dev;
        if (interior(x, node, (double)x->lres) && dev > worst) worst = dev;
      }
  assert_true(all <= 0.3);
  free(T);
  free(grid);
  return worst;
}

static void axis_lights_exact(void **state) {
  (void)state;
  static const double dirs[][2] = {{0, 0}, {90, 0}, {180, 0}, {270, 0}, {0, 90}, {0, -90}};
  static const int64_t dims[3] = {23, 17, 29};
  static const double sp[3] = {1, 1, 1};
  for (size_t i = 0; i < sizeof dirs / sizeof dirs[0]; i++)
    for (int res = 2; res <= 4; res += 2) {
      lfix f;
      lfix_open(&f, dims, sp, res, 0.5, dirs[i][0], dirs[i][1]);
      check_grid(&f, 1);
      lfix_close(&f);
    }
}

static void oblique_lights_close(void **state) {
  (void)state;
  static const double dirs[][2] = {{-60, 45}, {30, 20}, {135, -35}, {10, 80}, {200, 5}};
  static const int64_t dims[][3] = {{40, 36, 44}, {33, 21, 47}};
  static const double sps[][3] = {{1, 1, 1}, {1, 1.5, 0.8}};
  for (size_t i = 0; i < sizeof dirs / sizeof dirs[0]; i++)
    for (int v = 0; v < 2; v++) {
      lfix f;
      lfix_open(&f, dims[v], sps[v], 4, v ? 0.4 : 0.5, dirs[i][0], dirs[i][1]);
      double worst = check_grid(&f, 0);
      print_message("light %g,%g volume %d: worst interior |dT| %.4f\n", dirs[i][0], dirs[i][1],
                    v, worst);
      assert_true(worst <= 0.08);
      lfix_close(&f);
    }
}

/* Eye samples along oblique rays read, at every light level, the grid at
 * the node coordinate of their world position: (p / spacing_L - 0.5) /
 * (R / 2^L), clamped to the grid. */
static void eye_reads_level_grid(void **state) {
  (void)state;
  static const int64_t dims[3] = {37, 22, 29}; /* odd: level spacings are not 2^L */
  static const double sp[3] = {1, 1.5, 0.8};
  for (int L = 0; L <= 2; L++) {
    lfix f;
    memset(&f, 0, sizeof f);
    rf_volume_info in = {{dims[0], dims[1], dims[2]}, {sp[0], sp[1], sp[2]}, RF_DTYPE_UINT8}, il;
    assert_int_equal(rf_tf_parse("ramp:0,1,0.02", &f.tf, NULL, 0), RF_OK);
    rf_tf_set_range(f.tf, 0, 255);
    assert_int_equal(rf_tf_prepare(f.tf, 0.4), RF_OK);
    rf_render_settings_default(&f.s);
    f.s.tf = f.tf;
    f.s.step = 0.4;
    f.s.light = f.s.shadows = 1;
    f.s.shadow_res = 4;
    f.s.shadow_level = L;
    assert_int_equal(rf_grid_init(&f.x.g, &in, 8), RF_OK);
    assert_int_equal(rf__ctx_init(&f.x, &f.s), RF_OK);
    assert_int_equal(rf_level_info(&in, L, &il), RF_OK);
    const int res = 4 >> L;
    int64_t ln[3];
    for (int a = 0; a < 3; a++) {
      ln[a] = (il.dims[a] - 1 + res - 1) / res + 1;
      assert_int_equal(f.x.ln[a], ln[a]);
    }
    uint16_t *grid = malloc((size_t)(ln[0] * ln[1] * ln[2]) * sizeof *grid);
    assert_non_null(grid);
    for (int64_t k = 0; k < ln[2]; k++)
      for (int64_t j = 0; j < ln[1]; j++)
        for (int64_t i = 0; i < ln[0]; i++)
          grid[i + ln[0] * (j + ln[1] * k)] = (uint16_t)(3000 * i + 900 * j + 700 * k);
    f.x.lgrid = grid;
    static const double dirs[][3] = {{0.6, 0.5, 0.62}, {-0.3, 0.8, -0.52}, {1, 0, 0}};
    int64_t checked = 0;
    for (int d = 0; d < 3; d++) {
      double dir[3], o[3], n = 0;
      for (int a = 0; a < 3; a++) n += dirs[d][a] * dirs[d][a];
      for (int a = 0; a < 3; a++) {
        dir[a] = dirs[d][a] / sqrt(n);
        o[a] = 0.5 * f.x.box[a] - 40.0 * dir[a] + (a == 1 ? 0.37 : 0.0);
      }
      rf__ray r;
      rf__raydir rd;
      assert_true(rf__ray_start(&f.x, &r, &rd, o, dir));
      for (int32_t k = r.k; k < rf__kb(&f.x, r.texit); k++) {
        double want = 0;
        static const double wt[3] = {3000, 900, 700};
        for (int a = 0; a < 3; a++) {
          double p = o[a] + (double)k * f.x.dt * dir[a];
          double u = (p / il.spacing[a] - 0.5) / res;
          u = u < 0 ? 0 : u > (double)(ln[a] - 1) ? (double)(ln[a] - 1) : u;
          want += wt[a] * u;
        }
        double got = (double)rf__light_at(&f.x, &r, k) * 65535.0;
        if (fabs(got - want) > 0.05)
          fail_msg("level %d ray %d sample %d: read %.3f, want %.3f", L, d, k, got, want);
        checked++;
      }
    }
    assert_true(checked > 100);
    free(grid);
    lfix_close(&f);
  }
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(axis_lights_exact),
      cmocka_unit_test(oblique_lights_close),
      cmocka_unit_test(eye_reads_level_grid),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
