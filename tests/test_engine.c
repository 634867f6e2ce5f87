/* Unit tests of the engine's pieces: the grid and its ghost voxels, the home
 * table, the cell walk's sample ranges, the FTBL order (invariant 3) for
 * random parallel and perspective views, and phase grouping. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include "engine.h"
#include "rf_test_util.h"

static void test_grid_shape(void **state) {
  (void)state;
  rf_volume_info in = {{17, 16, 33}, {1, 2, 0.5}, RF_DTYPE_UINT8};
  rf_grid g;
  assert_int_equal(rf_grid_init(&g, &in, 8), RF_OK);
  assert_int_equal(g.ncells[0], 3);
  assert_int_equal(g.ncells[1], 2);
  assert_int_equal(g.ncells[2], 5);
  assert_int_equal(g.cells_total, 30);
  assert_int_equal(g.cell_dim, 8 + 2 * RF_GHOST);
  assert_int_equal(rf_grid_init(&g, &in, 1), RF_EINVAL);
  assert_int_equal(rf_grid_init(&g, &in, 1025), RF_EINVAL);
  int c[3];
  rf_grid_cell_coords(&g, rf_grid_cell_id(&g, 2, 1, 4), c);
  assert_int_equal(c[0], 2);
  assert_int_equal(c[1], 1);
  assert_int_equal(c[2], 4);
}

/* Every stored voxel of every cell equals the clamped volume voxel. */
static void test_cell_extract_ghosts(void **state) {
  (void)state;
  rf_volume *v = rft_volume(13, 9, 11, RF_DTYPE_INT16, 1.0);
  const rf_volume_info *in = rf_volume_get_info(v);
  rf_grid g;
  assert_int_equal(rf_grid_init(&g, in, 4), RF_OK);
  float *cell = malloc(g.cell_values * sizeof *cell);
  for (int64_t id = 0; id < g.cells_total; id++) {
    assert_int_equal(rf_cell_extract(&g, in->dtype, rf_volume_cdata(v), 0, in->dims[2], id, cell),
                     RF_OK);
    int c[3];
    rf_grid_cell_coords(&g, id, c);
    for (int k = 0; k < g.cell_dim; k++)
      for (int j = 0; j < g.cell_dim; j++)
        for (int i = 0; i < g.cell_dim; i++) {
          int64_t gi = c[0] * 4 - RF_GHOST + i, gj = c[1] * 4 - RF_GHOST + j,
                  gk = c[2] * 4 - RF_GHOST + k;
          gi = gi < 0 ? 0 : gi > 12 ? 12 : gi;
          gj = gj < 0 ? 0 : gj > 8 ? 8 : gj;
          gk = gk < 0 ? 0 : gk > 10 ? 10 : gk;
          float want = (float)rf_volume_value(v, gi, gj, gk);
          assert_true(cell[i + g.cell_dim * (j + g.cell_dim * k)] == want);
        }
  }
  /* A slab that misses the cell's planes is refused. */
  int64_t zlo, zhi;
  rf_cell_z_range(&g, g.cells_total - 1, &zlo, &zhi);
  assert_int_equal(zhi, 11);
  assert_int_equal(rf_cell_extract(&g, in->dtype, rf_volume_cdata(v), 0, zlo, g.cells_total - 1,
                                   cell),
                   RF_ERANGE);
  free(cell);
  rf_volume_close(&v);
}

static void test_home_balanced_deterministic(void **state) {
  (void)state;
  int32_t a[1000], b[1000];
  for (int workers = 1; workers <= 7; workers++) {
    assert_int_equal(rf_home_assign(1000, workers, 42, a), RF_OK);
    assert_int_equal(rf_home_assign(1000, workers, 42, b), RF_OK);
    assert_memory_equal(a, b, sizeof a);
    int count[7] = {0};
    for (int i = 0; i < 1000; i++) {
      assert_true(a[i] >= 0 && a[i] < workers);
      count[a[i]]++;
    }
    for (int w = 0; w < workers; w++) assert_true(count[w] == 1000 / workers || count[w] == 1000 / workers + 1);
  }
  assert_int_equal(rf_home_assign(1000, 4, 43, b), RF_OK);
  assert_true(memcmp(a, b, sizeof a) != 0); /* the seed matters */
  /* Not striped: neighbouring cells rarely share a home. */
  int same = 0;
  for (int i = 1; i < 1000; i++) same += b[i] == b[i - 1];
  assert_true(same < 400);
  assert_int_equal(rf_home_assign(10, 0, 1, a), RF_EINVAL);
}

static void ctx_for(rf__ctx *x, const rf_render_settings *s, const rf_volume_info *in, int cell) {
  memset(x, 0, sizeof *x);
  assert_int_equal(rf_grid_init(&x->g, in, cell), RF_OK);
  x->s = s;
  x->dt = s->step;
  for (int a = 0; a < 3; a++) {
    x->cw[a] = cell * in->spacing[a];
    x->inv_cw[a] = 1.0 / x->cw[a];
    x->inv_sp[a] = 1.0 / in->spacing[a];
    x->box[a] = in->dims[a] * in->spacing[a];
  }
}

/* A random azimuth, elevation (within +-89 degrees) and zoom, drawn in
 * that order. */
static void random_view(rf_camera *cam, uint64_t *seed) {
  cam->azimuth = (double)(rf__splitmix64(seed) % 36000) / 100.0 - 180.0;
  cam->elevation = (double)(rf__splitmix64(seed) % 17800) / 100.0 - 89.0;
  cam->zoom = 0.6 + (double)(rf__splitmix64(seed) % 300) / 100.0;
}

/* Invariant 3: along every ray, the cells it samples have strictly increasing
 * FTBL positions; and the visits' sample ranges tile the ray's range. */
static void check_view(const rf_render_settings *s, const rf_volume_info *in, int cell) {
  rf__ctx x;
  ctx_for(&x, s, in, cell);
  rf__view v;
  rf__view_setup(&v, &s->camera, &x.g, s->width, s->height);
  rf__keyfn kf;
  rf__view_keyfn(&v, &x.g, &kf);
  uint8_t *all = malloc((size_t)x.g.cells_total);
  memset(all, 1, (size_t)x.g.cells_total);
  rf__ftbl f;
  assert_int_equal(rf__ftbl_build(&f, &x.g, &kf, all), RF_OK);
  assert_int_equal(f.n, x.g.cells_total);
  int64_t kmin, layers;
  rf__key_range(&kf, &x.g, &kmin, &layers);
  assert_int_equal(f.key[0], kmin);
  assert_true(f.key[f.n - 1] <= kmin + layers - 1);
  int rays = 0;
  for (int y = 0; y < s->height; y++)
    for (int px = 0; px < s->width; px++) {
      double o[3], d[3];
      rf__ray r;
      rf__raydir rd;
      rf__view_ray(&v, px, y, o, d);
      if (!rf__ray_start(&x, &r, &rd, o, d)) continue;
      rays++;
      int32_t kfirst = r.k, klast = (int32_t)ceil(r.texit / s->step), kprev = r.k;
      int64_t prev = -1;
      do {
        int64_t p = f.pos[rf__ray_cell(&x, &r)];
        assert_true(p > prev);
        assert_int_equal(r.k, kprev); /* visits tile the samples */
        assert_true(r.kend >= r.k);
        kprev = r.kend;
        prev = p;
      } while (rf__ray_step(&x, &r));
      assert_int_equal(kprev, klast);
      assert_true(klast > kfirst);
    }
  assert_true(rays > s->width * s->height / 20);
  rf__ftbl_free(&f);
  free(all);
}

static void test_ftbl_order_random_views(void **state) {
  (void)state;
  rf_render_settings s;
  rf_render_settings_default(&s);
  s.width = 23;
  s.height = 19;
  s.step = 0.37;
  uint64_t seed = 99;
  rf_volume_info in = {{37, 29, 41}, {1.0, 1.3, 0.8}, RF_DTYPE_UINT8};
  for (int i = 0; i < 60; i++) {
    s.camera.projection = i % 2 ? RF_PROJECTION_PERSPECTIVE : RF_PROJECTION_PARALLEL;
    random_view(&s.camera, &seed);
    s.camera.fov = 10.0 + (double)(rf__splitmix64(&seed) % 80);
    check_view(&s, &in, 3 + i % 7);
  }
  /* Axis-aligned views: rays parallel to faces and through cell corners. */
  double az[] = {0, 90, 180, -90, 45};
  for (int i = 0; i < 10; i++) {
    s.camera.projection = i % 2 ? RF_PROJECTION_PERSPECTIVE : RF_PROJECTION_PARALLEL;
    s.camera.azimuth = az[i / 2];
    s.camera.elevation = 0;
    check_view(&s, &in, 4);
  }
}

/* The fast walks give the same bits as the plain ones: rf__ray_advance is
 * rf__ray_step then rf__ray_seek (cells, tnext, k, kend), with cells skipped
 * at random, rf__ray_seek_fast is rf__ray_seek, and rf__ray_dir +
 * rf__ray_start_dir is rf__ray_start. */
static void test_walk_fast_paths(void **state) {
  (void)state;
  rf_render_settings s;
  rf_render_settings_default(&s);
  s.width = 21;
  s.height = 17;
  uint64_t seed = 7;
  rf_volume_info in = {{37, 29, 41}, {1.0, 1.3, 0.8}, RF_DTYPE_UINT8};
  int64_t moves = 0;
  for (int i = 0; i < 40; i++) {
    s.step = i % 3 ? 0.37 + 0.01 * i : 0.5;
    s.camera.projection = i % 2 ? RF_PROJECTION_PERSPECTIVE : RF_PROJECTION_PARALLEL;
    random_view(&s.camera, &seed);
    rf__ctx x;
    ctx_for(&x, &s, &in, 3 + i % 6);
    uint8_t *empty = malloc((size_t)x.g.cells_total);
    for (int64_t c = 0; c < x.g.cells_total; c++) empty[c] = rf__splitmix64(&seed) % 3 == 0;
    x.empty = i % 4 ? empty : NULL;
    rf__view v;
    rf__view_setup(&v, &s.camera, &x.g, s.width, s.height);
    for (int y = 0; y < s.height; y++)
      for (int px = 0; px < s.width; px++) {
        double o[3], d[3];
        rf__ray a, b;
        rf__raydir ra, rd;
        rf__view_ray(&v, px, y, o, d);
        rf__ray_dir(&x, d, &rd);
        int ha = rf__ray_start(&x, &a, &ra, o, d), hb = rf__ray_start_dir(&x, &b, o, &rd);
        assert_int_equal(ha, hb);
        assert_true(a.dir == &ra && b.dir == &rd);
        if (!ha) continue;
        assert_memory_equal(&a.u0, &b.u0, sizeof a.u0);
        assert_memory_equal(ra.du, rd.du, sizeof ra.du);
        assert_memory_equal(ra.inv_d, rd.inv_d, sizeof ra.inv_d);
        assert_memory_equal(&a.tnext, &b.tnext, sizeof a.tnext);
        assert_memory_equal(&a.c, &b.c, sizeof a.c);
        assert_true(a.k0 == b.k0 && a.k == b.k && a.kend == b.kend && a.texit == b.texit);
        b = a;
        int sa = rf__ray_seek(&x, &a), sb = rf__ray_seek_fast(&x, &b);
        assert_int_equal(sa, sb);
        if (!sa) continue;
        assert_memory_equal(&a.c, &b.c, sizeof a.c);
        assert_int_equal(a.k, b.k);
        assert_int_equal(a.kend, b.kend);
        for (;;) {
          int ma = rf__ray_step(&x, &a) && rf__ray_seek(&x, &a), mb = rf__ray_advance(&x, &b);
          assert_int_equal(ma, mb);
          if (!ma) break;
          moves++;
          assert_memory_equal(&a.c, &b.c, sizeof a.c);
          assert_memory_equal(&a.tnext, &b.tnext, sizeof a.tnext);
          assert_int_equal(a.k, b.k);
          assert_int_equal(a.kend, b.kend);
        }
      }
    free(empty);
  }
  assert_true(moves > 20000);
}

/* A ray's entry state (cell, face t, k, kend) does not depend on the first
 * guess of its cell along a moving axis (inv_cw): entry_by_faces moves any
 * guess to the one cell whose faces bracket the entry t. Guesses off by a
 * rounding (1 / cw perturbed by an ulp either way), by cells (1.37 / cw),
 * and at cell 0 (0) give the exact guess's state, at random and edge views
 * (axis-aligned, 180 and 270 degrees, steep elevations). */
static void test_entry_guess_free(void **state) {
  (void)state;
  rf_render_settings s;
  rf_render_settings_default(&s);
  s.width = 19;
  s.height = 23;
  uint64_t seed = 11;
  rf_volume_info in = {{37, 29, 41}, {1.0, 1.3, 0.8}, RF_DTYPE_UINT8};
  const double az[] = {0, 90, 180, 270, -90, 45, 180, 270};
  const double el[] = {0, 0, 0, 89, 0, 35.26438968, -89, 0};
  int64_t checked = 0;
  for (int i = 0; i < 40; i++) {
    s.step = i % 3 ? 0.37 + 0.01 * i : 0.5;
    s.camera.projection = i % 2 ? RF_PROJECTION_PERSPECTIVE : RF_PROJECTION_PARALLEL;
    if (i < 16) {
      s.camera.azimuth = az[i / 2];
      s.camera.elevation = el[i / 2];
      s.camera.zoom = 1.0 + 0.5 * (i % 3);
    } else {
      random_view(&s.camera, &seed);
    }
    rf__ctx x, y;
    ctx_for(&x, &s, &in, 3 + i % 6);
    rf__view v;
    rf__view_setup(&v, &s.camera, &x.g, s.width, s.height);
    for (int g = 0; g < 4; g++) {
      y = x;
      for (int a = 0; a < 3; a++)
        y.inv_cw[a] = g == 0 ? nextafter(x.inv_cw[a], 0.0)
                    : g == 1 ? nextafter(x.inv_cw[a], 1e300)
                    : g == 2 ? 1.37 * x.inv_cw[a] : 0.0;
      for (int py = 0; py < s.height; py++)
        for (int px = 0; px < s.width; px++) {
          double o[3], d[3];
          rf__ray a, b;
          rf__raydir rd;
          rf__view_ray(&v, px, py, o, d);
          rf__ray_dir(&x, d, &rd);
          int ha = rf__ray_start_dir(&x, &a, o, &rd), hb = rf__ray_start_dir(&y, &b, o, &rd);
          assert_int_equal(ha, hb);
          if (!ha) continue;
          checked++;
          assert_memory_equal(&a.c, &b.c, sizeof a.c);
          assert_memory_equal(&a.tnext, &b.tnext, sizeof a.tnext);
          assert_memory_equal(&a.u0, &b.u0, sizeof a.u0);
          assert_true(a.k0 == b.k0 && a.k == b.k && a.kend == b.kend && a.texit == b.texit);
        }
    }
  }
  assert_true(checked > 20000);
}

/* rf__ray_start_dir2 is two calls of rf__ray_start_dir, byte for byte
 * (whatever the rays held before) and hit for hit: for neighbouring pixels
 * and for pixels far apart (a perspective view's two directions differ), at
 * random and edge views (axis-aligned, 180 and 270 degrees, steep
 * elevations, zooms that miss the box at the edges or not at all), odd
 * image sizes and cells of 3 to 8 voxels. */
static void test_start_pair(void **state) {
  (void)state;
  rf_render_settings s;
  rf_render_settings_default(&s);
  s.width = 19;
  s.height = 23;
  const int n = s.width * s.height;
  uint64_t seed = 13;
  rf_volume_info in = {{37, 29, 41}, {1.0, 1.3, 0.8}, RF_DTYPE_UINT8};
  const double az[] = {0, 90, 180, 270, -90, 45, 180, 270, 0, 90};
  const double el[] = {0, 0, 0, 89, 0, 35.26438968, -89, 0, 90, -90};
  int64_t both = 0, one = 0;
  for (int i = 0; i < 48; i++) {
    s.step = i % 3 ? 0.37 + 0.01 * i : 0.5;
    s.camera.projection = i % 2 ? RF_PROJECTION_PERSPECTIVE : RF_PROJECTION_PARALLEL;
    if (i < 20) {
      s.camera.azimuth = az[i / 2];
      s.camera.elevation = el[i / 2];
      s.camera.zoom = 0.6 + 0.7 * (i % 4);
    } else {
      random_view(&s.camera, &seed);
    }
    rf__ctx x;
    ctx_for(&x, &s, &in, 3 + i % 6);
    /* and entry guesses a rounding or cells off, which the pair must leave
     * to entry_by_faces (test_entry_guess_free) */
    for (int a = 0; a < 3; a++)
      x.inv_cw[a] = i % 4 == 1   ? nextafter(x.inv_cw[a], 0.0)
                    : i % 4 == 2 ? nextafter(x.inv_cw[a], 1e300)
                    : i % 8 == 3 ? 1.37 * x.inv_cw[a]
                                 : x.inv_cw[a];
    rf__view v;
    rf__view_setup(&v, &s.camera, &x.g, s.width, s.height);
    for (int k = 0; k < 2 * n; k++) {
      const int p = k % n, q = k < n ? (p + 1) % n : (int)((7 * (int64_t)p + 3) % n);
      double o[2][3], d[2][3];
      rf__raydir rd[2];
      rf__view_ray(&v, p % s.width, p / s.width, o[0], d[0]);
      rf__view_ray(&v, q % s.width, q / s.width, o[1], d[1]);
      rf__ray_dir(&x, d[0], &rd[0]);
      rf__ray_dir(&x, d[1], &rd[1]);
      /* a parallel view's rays share one record, as in the ray-front */
      const rf__raydir *r1 = v.perspective ? &rd[1] : &rd[0];
      rf__ray a[2], b[2];
      memset(a, 0xa5, sizeof a);
      memset(b, 0xa5, sizeof b);
      const int ha = rf__ray_start_dir(&x, &a[0], o[0], &rd[0]) |
                     rf__ray_start_dir(&x, &a[1], o[1], r1) << 1;
      const int hb = rf__ray_start_dir2(&x, &b[0], &b[1], o[0], o[1], &rd[0], r1);
      assert_int_equal(ha, hb);
      assert_memory_equal(a, b, sizeof a);
      both += ha == 3;
      one += ha == 1 || ha == 2;
    }
  }
  assert_true(both > 20000 && one > 500);
  /* Rays made by hand where the walk's faces and t_enter meet exactly: an
   * origin on the box's x = 0 face (t_enter = 0) and on interior cell
   * faces of y and z, moving along them by a tiny amount, up or down, or
   * not at all; with the entry guess a rounding below, so that a guess's
   * exit face is at t = t_enter exactly and entry_by_faces must move it. */
  rf__ctx x;
  s.step = 0.5;
  s.camera.projection = RF_PROJECTION_PARALLEL;
  ctx_for(&x, &s, &in, 4);
  for (int a = 0; a < 3; a++) x.inv_cw[a] = nextafter(x.inv_cw[a], 0.0);
  const double tiny[] = {0.0, 0x1p-60, -0x1p-60, 1e-16, -1e-16};
  int64_t hand = 0;
  for (int i = 0; i < 5; i++)
    for (int j = 0; j < 5; j++)
      for (int c = 1; c < 6; c++) {
        double o[2][3] = {{0.0, c * x.cw[1], (c + 1) * x.cw[2]}, {0.0, (c + 1) * x.cw[1], c * x.cw[2]}};
        double d[3] = {1.0, tiny[i], tiny[j]};
        rf__raydir rd;
        rf__ray_dir(&x, d, &rd);
        rf__ray a[2], b[2];
        memset(a, 0xa5, sizeof a);
        memset(b, 0xa5, sizeof b);
        const int ha = rf__ray_start_dir(&x, &a[0], o[0], &rd) | rf__ray_start_dir(&x, &a[1], o[1], &rd) << 1;
        const int hb = rf__ray_start_dir2(&x, &b[0], &b[1], o[0], o[1], &rd, &rd);
        assert_int_equal(ha, hb);
        assert_memory_equal(a, b, sizeof a);
        hand += ha == 3;
      }
  assert_true(hand >= 100);
}

static void test_phases(void **state) {
  (void)state;
  rf_render_settings s;
  rf_render_settings_default(&s);
  rf_volume_info in = {{32, 32, 32}, {1, 1, 1}, RF_DTYPE_UINT8};
  rf_grid g;
  assert_int_equal(rf_grid_init(&g, &in, 8), RF_OK);
  int ph[200];
  s.frames = 200;
  s.camera.azimuth = 0.5;
  s.rotate = 1; /* azimuth 0.5..199.5: the octant changes at 90 and 180 */
  s.frames_per_phase = 1000;
  assert_int_equal(rf_render_phases(&s, &g, ph), 3);
  assert_int_equal(ph[89], 0);
  assert_int_equal(ph[90], 1); /* azimuth 90.5 */
  assert_int_equal(ph[179], 1);
  assert_int_equal(ph[180], 2);
  s.frames_per_phase = 30;
  int n = rf_render_phases(&s, &g, ph);
  for (int f = 1; f < 200; f++) assert_true(ph[f] == ph[f - 1] || ph[f] == ph[f - 1] + 1);
  assert_int_equal(n, 3 + 3 + 1); /* octants of 90, 90 and 20 frames */
  s.frames_per_phase = 1;
  assert_int_equal(rf_render_phases(&s, &g, ph), 200);
}

static void test_traversal_orders(void **state) {
  (void)state;
  const int W = 13, H = 10;
  uint8_t mine[10];
  for (int y = 0; y < H; y++) mine[y] = (y / 2) % 2 == 0;
  for (int t = 0; t < 4; t++) {
    int32_t *o;
    int64_t n;
    assert_int_equal(rf__pixel_order((rf_traversal)t, W, H, mine, &o, &n), RF_OK);
    assert_int_equal(n, 6 * W); /* rows 0,1,4,5,8,9 */
    uint8_t seen[130] = {0};
    for (int64_t i = 0; i < n; i++) {
      assert_true(o[i] >= 0 && o[i] < W * H);
      assert_true(mine[o[i] / W]);
      assert_false(seen[o[i]]);
      seen[o[i]] = 1;
    }
    free(o);
  }
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_grid_shape),
      cmocka_unit_test(test_cell_extract_ghosts),
      cmocka_unit_test(test_home_balanced_deterministic),
      cmocka_unit_test(test_ftbl_order_random_views),
      cmocka_unit_test(test_walk_fast_paths),
      cmocka_unit_test(test_entry_guess_free),
      cmocka_unit_test(test_start_pair),
      cmocka_unit_test(test_phases),
      cmocka_unit_test(test_traversal_orders),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
