/* Coherence beyond one sweep (docs/design.md, Phases and Held cells):
 *  - perspective frames share a sweep when their clamped eye cells agree,
 *    and the FTBL of the phase's first frame rises by exactly one per cell
 *    along every ray of every frame in the phase;
 *  - the ray-front keeps its cells when a sweep ends: one frame per sweep
 *    fetches about what all frames in one sweep fetch, never refetches in a
 *    sweep, and no more than the best LRU baseline at any cache size;
 *  - a lasting renderer serves a repeated view from its held cells, with no
 *    fetch and no decompression;
 *  - auto stripes balance many workers. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#define RFT_TAG "coherence"
#include "engine.h"
#include "rf_test_util.h"

static rf_volume *head;
static rf_tf *tf;

static int setup(void **state) {
  const int64_t dims[3] = {48, 48, 48};
  rf_dataset d;
  if (rf_dataset_parse("head", &d) != RF_OK || rf_dataset_volume(d, dims, &head) != RF_OK ||
      rf_tf_parse("head", &tf, NULL, 0) != RF_OK)
    return -1;
  rf_tf_set_range(tf, 0, 255);
  rf_tf_prepare(tf, 0.5);
  return rft_setup(state);
}

static int teardown(void **state) {
  rf_volume_close(&head);
  rf_tf_close(&tf);
  return rft_teardown(state);
}

static void animation(rf_render_settings *s, int frames, rf_projection proj) {
  rf_render_settings_default(s);
  s->tf = tf, s->width = 48, s->height = 40, s->step = 0.5, s->workers = 2;
  s->frames = frames, s->rotate = 1, s->cache_cells = 64;
  s->camera.projection = proj, s->camera.azimuth = 20, s->camera.elevation = 15;
}

static uint64_t sum(const rf_worker_stats *w, int n, size_t off) {
  uint64_t t = 0;
  for (int i = 0; i < n; i++) t += *(const uint64_t *)((const char *)&w[i] + off);
  return t;
}
#define SUM(w, n, field) sum(w, n, offsetof(rf_worker_stats, field))

/* Along every 3rd pixel's ray of every frame, each cell step raises the key
 * of the phase's first frame by exactly one. */
static void keys_rise_along_rays(const rf_render_settings *s, const rf_grid *g, int f0, int nf) {
  rf__ctx x;
  memset(&x, 0, sizeof x);
  x.g = *g;
  assert_int_equal(rf__ctx_init(&x, s), RF_OK);
  rf_camera cam;
  rf__view v;
  rf__keyfn kf;
  rf__frame_keyfn(s, g, f0, &kf);
  int64_t steps = 0;
  for (int f = f0; f < f0 + nf; f++) {
    rf__frame_camera(s, f, &cam);
    rf__view_setup(&v, &cam, g, s->width, s->height);
    for (int y = 0; y < s->height; y += 3)
      for (int px = 0; px < s->width; px += 3) {
        double o[3], d[3];
        rf__ray r;
        rf__raydir rd;
        rf__view_ray(&v, px, y, o, d);
        if (!rf__ray_start(&x, &r, &rd, o, d)) continue;
        int c[3] = {r.c[0], r.c[1], r.c[2]};
        int64_t k = rf__key(&kf, c);
        while (rf__ray_step(&x, &r)) {
          int n[3] = {r.c[0], r.c[1], r.c[2]};
          int64_t kn = rf__key(&kf, n);
          if (kn != k + 1) fail_msg("frame %d pixel (%d,%d): key %lld after %lld", f, px, y,
                                    (long long)kn, (long long)k);
          k = kn;
          steps++;
        }
      }
  }
  assert_true(steps > 1000);
}

static void test_perspective_phases(void **state) {
  (void)state;
  rf_render_settings s;
  rf_grid g;
  int phase_of[30];
  animation(&s, 30, RF_PROJECTION_PERSPECTIVE);
  assert_int_equal(rf_grid_init(&g, rf_volume_get_info(head), 8), RF_OK);
  assert_int_equal(rf_render_phases(&s, &g, phase_of), 1); /* the eye stays outside */
  keys_rise_along_rays(&s, &g, 0, 30);
  /* Zoomed in until the eye is inside the grid: frames still share phases
   * only where the order holds. */
  s.camera.zoom = 4;
  int phases = rf_render_phases(&s, &g, phase_of);
  assert_true(phases >= 1);
  for (int f = 0; f < 30;) {
    int n = 1;
    while (f + n < 30 && phase_of[f + n] == phase_of[f]) n++;
    keys_rise_along_rays(&s, &g, f, n);
    f += n;
  }
}

/* The same frames one per sweep and all in one sweep: the same bits, and
 * with a cache that holds the working set, almost the same fetches. */
static void test_cells_outlive_a_sweep(void **state) {
  (void)state;
  for (int proj = 0; proj < 2; proj++) {
    rf_render_settings s;
    rf_worker_stats one[2], each[2];
    rf_image *a = NULL, *b = NULL;
    animation(&s, 12, proj ? RF_PROJECTION_PERSPECTIVE : RF_PROJECTION_PARALLEL);
    s.cache_cells = 4096;
    assert_int_equal(rft_render_shm(head, &s, 8, &a, one, NULL), RF_OK);
    assert_int_equal(one[0].phases, 1);
    s.frames_per_phase = 1;
    assert_int_equal(rft_render_shm(head, &s, 8, &b, each, NULL), RF_OK);
    assert_int_equal(each[0].phases, 12);
    for (int w = 0; w < 2; w++) { /* the first phase ends inside the render, before the rest */
      assert_true(one[w].first_phase_s > 0 && one[w].first_phase_s <= one[w].render_s);
      assert_true(each[w].first_phase_s > 0 && each[w].first_phase_s < each[w].render_s);
    }
    assert_true(rft_same_image(a, b));
    uint64_t f1 = SUM(one, 2, fetches), f12 = SUM(each, 2, fetches);
    assert_true(f1 > 0);
    if (f12 * 100 > f1 * 105)
      fail_msg("one frame per sweep fetched %llu cells, all in one sweep %llu",
               (unsigned long long)f12, (unsigned long long)f1);
    assert_int_equal(SUM(each, 2, refetches), 0);
    assert_true(SUM(each, 2, cache_hits) > 0);
    rf_image_close(&a);
    rf_image_close(&b);
  }
}

/* At every cache size the ray-front at one frame per sweep fetches no more
 * than the best LRU baseline, never refetches, and holds at most C cells. */
static void test_no_worse_than_lru(void **state) {
  (void)state;
  static const int caches[] = {1, 8, 64, 4096};
  for (size_t i = 0; i < sizeof caches / sizeof caches[0]; i++) {
    rf_render_settings s;
    animation(&s, 8, RF_PROJECTION_PARALLEL);
    s.frames_per_phase = 1;
    s.cache_cells = caches[i];
    uint64_t best = UINT64_MAX, ours = 0;
    for (int t = 0; t < RF_TRAVERSAL_COUNT; t++) {
      rf_worker_stats pw[2];
      rf_image *img = NULL;
      s.traversal = (rf_traversal)t;
      assert_int_equal(rft_render_shm(head, &s, 8, &img, pw, NULL), RF_OK);
      uint64_t f = SUM(pw, 2, fetches);
      if (t == RF_TRAVERSAL_RAYFRONT) {
        ours = f;
        assert_int_equal(SUM(pw, 2, refetches), 0);
        for (int w = 0; w < 2; w++) {
          size_t cell = (size_t)(8 + 2 * RF_GHOST) * (8 + 2 * RF_GHOST) * (8 + 2 * RF_GHOST);
          assert_true(pw[w].peak_cache_bytes <= (uint64_t)caches[i] * cell * sizeof(float) +
                                                    (1u << 20));
        }
      } else if (f < best) {
        best = f;
      }
      rf_image_close(&img);
    }
    if (ours > best)
      fail_msg("cache %d: the ray-front fetched %llu cells, the best baseline %llu", caches[i],
               (unsigned long long)ours, (unsigned long long)best);
  }
}

/* A lasting renderer on a store: the same view again is served from the held
 * cells (no fetch, no decompression), with the same bits; a turned view
 * fetches only cells it does not hold. */
static void test_renderer_keeps_cells(void **state) {
  (void)state;
  const char *path = rft_path("head.rfb");
  assert_int_equal(rft_store(path, head, 8, 2), RF_OK);
  rf_renderer *r = rft_renderer(NULL, path, 16);
  assert_non_null(r);
  rf_render_settings s;
  animation(&s, 1, RF_PROJECTION_PARALLEL);
  s.cache_cells = 4096;
  rf_image *a = NULL, *b = NULL;
  rf_worker_stats pw[2];
  assert_int_equal(rf_image_create(&a, s.width, s.height, 1), RF_OK);
  assert_int_equal(rf_image_create(&b, s.width, s.height, 1), RF_OK);
  assert_int_equal(rf_renderer_render(r, &s, a, pw, NULL, 0), RF_OK);
  uint64_t first = SUM(pw, 2, fetches);
  assert_true(first > 0);
  assert_int_equal(SUM(pw, 2, decompressions), first);
  assert_int_equal(rf_renderer_cells_held(r), (int64_t)first);
  assert_int_equal(rf_renderer_render(r, &s, b, pw, NULL, 0), RF_OK);
  assert_int_equal(SUM(pw, 2, fetches), 0);
  assert_int_equal(SUM(pw, 2, decompressions), 0);
  assert_int_equal(SUM(pw, 2, cache_hits), first);
  assert_true(rft_same_image(a, b));
  s.camera.azimuth += 2;
  assert_int_equal(rf_renderer_render(r, &s, b, pw, NULL, 0), RF_OK);
  assert_true(SUM(pw, 2, fetches) < first / 4);
  assert_int_equal(SUM(pw, 2, fetches), SUM(pw, 2, decompressions));
  /* A smaller cache: the held set is rebuilt, never larger than C a worker. */
  s.cache_cells = 3;
  assert_int_equal(rf_renderer_render(r, &s, b, pw, NULL, 0), RF_OK);
  assert_true(rf_renderer_cells_held(r) <= 6);
  assert_int_equal(SUM(pw, 2, refetches), 0);
  rf_image_close(&a);
  rf_image_close(&b);
  rf_renderer_close(&r);
}

static void test_auto_stripes(void **state) {
  (void)state;
  rf_render_settings s;
  rf_render_settings_default(&s);
  assert_int_equal(s.stripe, 0);
  static const int cases[][3] = {{256, 2, 8}, {256, 32, 2}, {256, 8, 8}, {256, 16, 4},
                                 {17, 8, 1},  {1, 1, 1},    {4096, 1, 8}};
  for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
    s.height = cases[i][0], s.workers = cases[i][1];
    assert_int_equal(rf_render_stripe_height(&s), cases[i][2]);
  }
  s.stripe = 5;
  assert_int_equal(rf_render_stripe_height(&s), 5);
  /* 32 workers at 256^2: the busiest takes at most 1.10x the mean samples. */
  animation(&s, 1, RF_PROJECTION_PARALLEL);
  s.width = s.height = 256, s.workers = 32, s.stripe = 0;
  rf_worker_stats pw[32];
  rf_image *img = NULL;
  assert_int_equal(rft_render_shm(head, &s, 8, &img, pw, NULL), RF_OK);
  uint64_t most = 0, total = 0;
  for (int w = 0; w < 32; w++) {
    total += pw[w].samples;
    if (pw[w].samples > most) most = pw[w].samples;
  }
  if (most * 32 * 100 > total * 110)
    fail_msg("busiest worker %llu samples, mean %llu", (unsigned long long)most,
             (unsigned long long)(total / 32));
  rf_image_close(&img);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_perspective_phases), cmocka_unit_test(test_cells_outlive_a_sweep),
      cmocka_unit_test(test_no_worse_than_lru),  cmocka_unit_test(test_renderer_keeps_cells),
      cmocka_unit_test(test_auto_stripes),
  };
  return cmocka_run_group_tests(tests, setup, teardown);
}
