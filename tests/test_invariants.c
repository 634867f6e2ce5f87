/* The invariants of docs/design.md, "Invariants", held on real renders:
 *  1. one image whatever the path (traversal, cell size, workers, stripes,
 *     cache, frames per phase, skipping, projection, shading, dtype);
 *  2. no seams: bricked renders equal the unbricked reference;
 *  4. thrashless: the ray-front never refetches, at any cache size, even with
 *     late, out-of-order arrivals; the baselines do at small caches;
 *  5. bounded memory: never more than C cells held;
 *  6. exact skipping: empty cells are never requested and change nothing;
 * and the counters' identity fetches == cells_needed + wasted + refetches. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>
#include <pthread.h>

#include "engine.h"
#include "fake_provider.h"
#include "rf_internal.h"
#include "rf_test_util.h"

typedef struct fixture {
  rf_volume *vol;
  rf_tf *tf;
} fixture;

static int setup(void **state) {
  fixture *f = calloc(1, sizeof *f);
  f->vol = rft_volume(40, 36, 44, RF_DTYPE_UINT8, 1.0);
  if (rf_tf_parse("ramp:0.15,0.9,0.6", &f->tf, NULL, 0) != RF_OK) return -1;
  rf_tf_set_range(f->tf, 0, 255);
  rf_tf_prepare(f->tf, 0.5);
  *state = f;
  return f->vol ? 0 : -1;
}

static int teardown(void **state) {
  fixture *f = *state;
  rf_volume_close(&f->vol);
  rf_tf_close(&f->tf);
  free(f);
  return 0;
}

static void base_settings(rf_render_settings *s, const rf_tf *tf) {
  rf_render_settings_default(s);
  s->tf = tf;
  s->width = 40, s->height = 34, s->frames = 3, s->rotate = 4, s->step = 0.5;
  s->cache_cells = 4, s->workers = 2, s->stripe = 4;
}

static void check_identity(const rf_worker_stats *w, int n) {
  for (int i = 0; i < n; i++)
    assert_int_equal(w[i].fetches, w[i].cells_needed + w[i].wasted_fetches + w[i].refetches);
}

static rf_image *reference(const rf_volume *vol, const rf_render_settings *s) {
  rf_image *ref = NULL;
  assert_int_equal(rf_image_create(&ref, s->width, s->height, s->frames), RF_OK);
  assert_int_equal(rf_render_reference(s, vol, ref), RF_OK);
  assert_true(rft_coverage(ref) > 0.05 * s->width * s->height * s->frames);
  return ref;
}

/* Invariants 1 and 2 over a mixed sample of the whole parameter space. */
static void matrix(const rf_volume *vol, rf_render_settings *s, int combos) {
  rf_image *ref = reference(vol, s);
  static const int cells[] = {3, 4, 8, 16, 64};
  static const int caches[] = {1, 2, 5, 100000};
  static const int stripes[] = {1, 3, 8, 64};
  uint64_t rng = 12345;
  for (int i = 0; i < combos; i++) {
    rf_render_settings t = *s;
    t.traversal = (rf_traversal)(i % 4);
    int cell = cells[(i / 4) % 5];
    t.workers = 1 + (int)(rf__splitmix64(&rng) % 3);
    t.stripe = stripes[rf__splitmix64(&rng) % 4];
    t.cache_cells = caches[rf__splitmix64(&rng) % 4];
    t.frames_per_phase = (int)(rf__splitmix64(&rng) % 3); /* 0 = auto, 1, 2 */
    t.skip_empty = (int)(rf__splitmix64(&rng) % 2);
    t.fetch_ahead = (rf_fetch_ahead)((i / 7) % 3); /* shm: on activation, ahead, on activation */
    rf_image *img = NULL;
    rf_worker_stats pw[3];
    assert_int_equal(rft_render_shm(vol, &t, cell, &img, pw, NULL), RF_OK);
    if (!rft_same_image(img, ref))
      fail_msg("image differs: traversal %d cell %d workers %d stripe %d cache %d fpp %d skip %d "
               "fetch-ahead %d", t.traversal, cell, t.workers, t.stripe, t.cache_cells,
               t.frames_per_phase, t.skip_empty, (int)t.fetch_ahead);
    check_identity(pw, t.workers);
    if (t.traversal == RF_TRAVERSAL_RAYFRONT)
      for (int w = 0; w < t.workers; w++) {
        assert_int_equal(pw[w].refetches, 0);
        if (t.fetch_ahead != RF_FETCH_AHEAD_ALWAYS) /* on activation: only cells sampled */
          assert_int_equal(pw[w].wasted_fetches, 0);
      }
    rf_image_close(&img);
  }
  rf_image_close(&ref);
}

static void test_identical_parallel(void **state) {
  fixture *f = *state;
  rf_render_settings s;
  base_settings(&s, f->tf);
  matrix(f->vol, &s, 80);
}

static void test_identical_parallel_shaded(void **state) {
  fixture *f = *state;
  rf_render_settings s;
  base_settings(&s, f->tf);
  s.shading = 1;
  s.camera.elevation = -35;
  s.camera.azimuth = 200;
  matrix(f->vol, &s, 60);
}

static void test_identical_perspective(void **state) {
  fixture *f = *state;
  rf_render_settings s;
  base_settings(&s, f->tf);
  s.camera.projection = RF_PROJECTION_PERSPECTIVE;
  s.camera.fov = 40;
  s.camera.zoom = 1.3;
  s.shading = 1;
  s.opacity_threshold = 0.7f;
  matrix(f->vol, &s, 60);
}

/* Views along the axes: rays in cell faces, through edges and corners. */
static void test_identical_axis_views(void **state) {
  fixture *f = *state;
  rf_render_settings s;
  base_settings(&s, f->tf);
  s.frames = 4;
  s.rotate = 90;
  s.camera.azimuth = 0;
  s.camera.elevation = 0;
  s.step = 1.0;
  rf_tf *tf = NULL;
  assert_int_equal(rf_tf_parse("ramp:0.15,0.9,0.6", &tf, NULL, 0), RF_OK);
  rf_tf_set_range(tf, 0, 255);
  rf_tf_prepare(tf, 1.0);
  s.tf = tf;
  matrix(f->vol, &s, 24);
  rf_tf_close(&tf);
}

/* Every dtype goes through the same float path as the reference. */
static void test_identical_dtypes(void **state) {
  fixture *f = *state;
  const rf_dtype types[] = {RF_DTYPE_UINT16, RF_DTYPE_INT16, RF_DTYPE_FLOAT32};
  const double lo[] = {0, -3000, 0}, hi[] = {51000, 22500, 1};
  for (int i = 0; i < 3; i++) {
    rf_volume *v = rft_volume(21, 26, 19, types[i], 0.7);
    rf_tf *tf = NULL;
    assert_int_equal(rf_tf_parse("ramp:0.2,0.8,0.9", &tf, NULL, 0), RF_OK);
    rf_tf_set_range(tf, lo[i], hi[i]);
    rf_tf_prepare(tf, 0.3);
    rf_render_settings s;
    base_settings(&s, tf);
    s.step = 0.3;
    s.shading = i != 1;
    matrix(v, &s, 12);
    rf_tf_close(&tf);
    rf_volume_close(&v);
  }
  (void)f;
}

/* Render one worker's share through the fake provider (late, out-of-order
 * arrivals; no home cells). */
static rf_status render_fake(const rf_volume *vol, const rf_render_settings *s, int cell,
                             int delay, int fail_at, rf_image *img, rf_worker_stats *pw,
                             int *max_held, int *violations, uint8_t *requested) {
  rf_shm *shm = NULL;
  assert_int_equal(rf_shm_create(&shm, vol, cell, 1, 1), RF_OK);
  rf_status st = RF_OK;
  for (int w = 0; w < s->workers && st == RF_OK; w++) {
    fake_config cfg = {shm, 7u + (uint64_t)w, delay, fail_at, violations, &max_held[w], requested};
    rf_provider *p = NULL;
    assert_int_equal(rf_provider_open(&p, &fake_methods, &cfg), RF_OK);
    st = rf_worker_render(s, p, w, img, &pw[w]);
    rf_provider_close(&p);
  }
  rf_shm_close(&shm);
  return st;
}

/* Invariants 4 and 5: at C = 1, 2, 7 the ray-front loads each cell at most
 * once per phase and holds at most C cells, with arrivals up to 6 polls
 * late and out of order; its image is still the reference. */
static void test_thrashless_bounded(void **state) {
  fixture *f = *state;
  rf_render_settings s;
  base_settings(&s, f->tf);
  s.workers = 2;
  rf_image *ref = reference(f->vol, &s);
  const int caches[] = {1, 2, 7};
  for (int i = 0; i < 3; i++) {
    s.cache_cells = caches[i];
    rf_image *img = NULL;
    rf_worker_stats pw[2];
    int held[2] = {0, 0}, bad = 0;
    assert_int_equal(rf_image_create(&img, s.width, s.height, s.frames), RF_OK);
    assert_int_equal(render_fake(f->vol, &s, 4, 6, 0, img, pw, held, &bad, NULL), RF_OK);
    assert_true(rft_same_image(img, ref));
    assert_int_equal(bad, 0);
    for (int w = 0; w < 2; w++) {
      assert_int_equal(pw[w].refetches, 0);
      assert_true(pw[w].cells_needed > 50);
      assert_true(held[w] >= 1 && held[w] <= s.cache_cells);
      assert_true(pw[w].peak_cache_bytes <= (uint64_t)s.cache_cells * 12 * 12 * 12 * 4);
    }
    check_identity(pw, 2);
    rf_image_close(&img);
  }
  rf_image_close(&ref);
}

/* The counters are honest: a baseline with a small cache thrashes, and with
 * a cache of every cell it fetches each needed cell exactly once. */
static void test_baselines_thrash(void **state) {
  fixture *f = *state;
  rf_render_settings s;
  base_settings(&s, f->tf);
  s.frames = 1;
  for (int t = 1; t < 4; t++) {
    s.traversal = (rf_traversal)t;
    rf_worker_stats small[2], big[2], front[2];
    rf_image *a = NULL, *b = NULL, *c = NULL;
    s.cache_cells = 2;
    assert_int_equal(rft_render_shm(f->vol, &s, 4, &a, small, NULL), RF_OK);
    s.cache_cells = 100000;
    assert_int_equal(rft_render_shm(f->vol, &s, 4, &b, big, NULL), RF_OK);
    s.traversal = RF_TRAVERSAL_RAYFRONT;
    s.cache_cells = 2;
    assert_int_equal(rft_render_shm(f->vol, &s, 4, &c, front, NULL), RF_OK);
    s.traversal = (rf_traversal)t;
    for (int w = 0; w < 2; w++) {
      assert_true(small[w].refetches > small[w].cells_needed); /* thrash */
      assert_true(small[w].fetches > 3 * front[w].fetches);
      assert_int_equal(big[w].refetches, 0);
      assert_int_equal(big[w].fetches, big[w].cells_needed);
      assert_int_equal(small[w].cells_needed, front[w].cells_needed); /* same cells sampled */
      assert_true(big[w].cache_hits > 0);
    }
    check_identity(small, 2);
    assert_true(rft_same_image(a, b) && rft_same_image(a, c));
    rf_image_close(&a);
    rf_image_close(&b);
    rf_image_close(&c);
  }
}

/* Multi-frame phases: with all 6 frames in one phase every needed cell is
 * loaded once for all of them, so fetches drop, and the frames don't change.
 * Without skipping the samples are the same too; with it, a cell's mask is
 * made once the cell has served enough sample positions, which comes
 * sooner in the rays' order of one phase than of six, so the count may
 * differ (never above the unskipped one). */
static void test_multiframe_phase(void **state) {
  fixture *f = *state;
  rf_render_settings s;
  base_settings(&s, f->tf);
  s.frames = 6;
  s.rotate = 2;
  s.camera.azimuth = 20;
  for (int skip = 0; skip < 2; skip++) {
    rf_worker_stats one[2], all[2], none[2];
    rf_image *a = NULL, *b = NULL, *c = NULL;
    s.skip_empty = skip;
    s.frames_per_phase = 1;
    assert_int_equal(rft_render_shm(f->vol, &s, 4, &a, one, NULL), RF_OK);
    s.frames_per_phase = 6;
    assert_int_equal(rft_render_shm(f->vol, &s, 4, &b, all, NULL), RF_OK);
    assert_true(rft_same_image(a, b));
    s.skip_empty = 0;
    assert_int_equal(rft_render_shm(f->vol, &s, 4, &c, none, NULL), RF_OK);
    assert_true(rft_same_image(a, c));
    for (int w = 0; w < 2; w++) {
      assert_int_equal(one[w].phases, 6);
      assert_int_equal(all[w].phases, 1);
      assert_int_equal(all[w].refetches, 0);
      /* Each cell at most once for the phase: no more loads than the grid's
       * non-home cells, and far fewer than six separate sweeps. */
      assert_true(all[w].fetches <= (uint64_t)(10 * 9 * 11));
      assert_true(5 * all[w].fetches < 2 * one[w].fetches);
      if (!skip) assert_int_equal(one[w].samples, all[w].samples);
      assert_true(one[w].samples <= none[w].samples && all[w].samples <= none[w].samples);
    }
    rf_image_close(&a);
    rf_image_close(&b);
    rf_image_close(&c);
  }
}

/* Invariant 6: a cell whose values map to zero opacity is never requested
 * and never sampled, and the image is unchanged. */
static void test_skipping_exact(void **state) {
  fixture *f = *state;
  rf_render_settings s;
  base_settings(&s, f->tf);
  s.workers = 1;
  rf_shm *shm = NULL;
  assert_int_equal(rf_shm_create(&shm, f->vol, 4, 1, 1), RF_OK);
  const rf_grid *g = rf_shm_grid(shm);
  int64_t n = g->cells_total;
  float *lo = malloc((size_t)n * sizeof *lo), *hi = malloc((size_t)n * sizeof *hi);
  rf_shm_config sc = {shm, 0};
  rf_provider *p = NULL;
  assert_int_equal(rf_provider_open(&p, &rf_shm_methods, &sc), RF_OK);
  assert_int_equal(rf_provider_get_methods(p)->cell_ranges(rf_provider_state(p), lo, hi), RF_OK);
  rf_provider_close(&p);
  int64_t empty = 0;
  for (int64_t c = 0; c < n; c++) empty += rf_tf_range_is_empty(f->tf, lo[c], hi[c]);
  assert_true(empty > n / 10 && empty < n); /* the test volume has both kinds */
  rf_image *a = NULL, *b = NULL;
  rf_worker_stats on[1], off[1];
  int held[1] = {0}, bad = 0;
  uint8_t *req_on = calloc((size_t)n, 1), *req_off = calloc((size_t)n, 1);
  assert_int_equal(rf_image_create(&a, s.width, s.height, s.frames), RF_OK);
  assert_int_equal(rf_image_create(&b, s.width, s.height, s.frames), RF_OK);
  s.skip_empty = 1;
  assert_int_equal(render_fake(f->vol, &s, 4, 2, 0, a, on, held, &bad, req_on), RF_OK);
  s.skip_empty = 0;
  assert_int_equal(render_fake(f->vol, &s, 4, 2, 0, b, off, held, &bad, req_off), RF_OK);
  assert_true(rft_same_image(a, b));
  int64_t skipped_requested = 0, empty_requested_off = 0;
  for (int64_t c = 0; c < n; c++)
    if (rf_tf_range_is_empty(f->tf, lo[c], hi[c])) {
      skipped_requested += req_on[c];
      empty_requested_off += req_off[c];
    }
  assert_int_equal(skipped_requested, 0);
  assert_true(empty_requested_off > 0); /* without skipping they are loaded */
  assert_true(on[0].fetches < off[0].fetches);
  assert_true(on[0].samples < off[0].samples);
  assert_int_equal(bad, 0);
  free(req_on);
  free(req_off);
  free(lo);
  free(hi);
  rf_image_close(&a);
  rf_image_close(&b);
  rf_shm_close(&shm);
}

/* Skipping inside a cell: in every cell a dot of matter in one corner and
 * nothing elsewhere, so no cell is empty and every cell holds empty blocks.
 * Each ray skips the samples outside the box of its cell's non-empty blocks
 * and its leading empty blocks inside it, unshaded, shaded and lit with
 * shadows: the image is the unbricked reference's and the same with
 * skipping off, in every dtype (float32 with NaN voxels in empty space,
 * which keep their blocks from being skipped) and across workers, cells,
 * caches and the disk provider, while far fewer samples are taken. */
static void test_block_skipping_exact(void **state) {
  (void)state;
  assert_int_equal(rft_scratch_open("invariants"), 0);
  const rf_dtype types[] = {RF_DTYPE_UINT8, RF_DTYPE_UINT16, RF_DTYPE_INT16, RF_DTYPE_FLOAT32};
  rf_tf *tf = NULL;
  assert_int_equal(rf_tf_parse("ramp:0.3,0.6,0.8", &tf, NULL, 0), RF_OK);
  rf_tf_set_range(tf, 0, 200);
  rf_tf_prepare(tf, 0.5);
  uint64_t u8_samples = 0;
  for (int t = 0; t < 4; t++) {
    rf_volume_info in = {{33, 30, 28}, {1, 1, 1}, types[t]};
    rf_volume *v = NULL;
    assert_int_equal(rf_volume_create(&v, &in), RF_OK);
    for (int64_t k = 0; k < 28; k++)
      for (int64_t j = 0; j < 30; j++)
        for (int64_t i = 0; i < 33; i++) {
          const int dot = i % 8 < 3 && j % 8 < 3 && k % 8 < 2; /* one corner of each 8^3 */
          const double val = dot ? 200.0 - 10.0 * (double)(i % 8) : 0.0;
          const size_t at = (size_t)i + 33u * ((size_t)j + 30u * (size_t)k);
          switch (types[t]) {
          case RF_DTYPE_UINT8: ((uint8_t *)rf_volume_data(v))[at] = (uint8_t)val; break;
          case RF_DTYPE_UINT16: ((uint16_t *)rf_volume_data(v))[at] = (uint16_t)val; break;
          case RF_DTYPE_INT16: ((int16_t *)rf_volume_data(v))[at] = (int16_t)val; break;
          case RF_DTYPE_FLOAT32:
            ((float *)rf_volume_data(v))[at] =
                i == 21 && j == 13 && k % 5 == 1 ? NAN : (float)val; /* in empty space */
            break;
          }
        }
    rf_render_settings s;
    base_settings(&s, tf);
    s.frames = 2;
    s.width = 120, s.height = 100; /* a mask is made once its cell has served D^3 positions */
    s.camera.azimuth = 35;
    s.camera.elevation = 25;
    for (int mode = 0; mode < 3; mode++) { /* unshaded, shaded, lit with shadows */
      s.shading = mode >= 1;
      s.light = s.shadows = mode == 2;
      rf_image *ref = reference(v, &s);
      rf_worker_stats off[3], on[3];
      rf_image *img = NULL;
      s.skip_empty = 0;
      s.workers = 1;
      assert_int_equal(rft_render_shm(v, &s, 8, &img, off, NULL), RF_OK);
      assert_true(rft_same_image(img, ref));
      rf_image_close(&img);
      s.skip_empty = 1;
      assert_int_equal(rft_render_shm(v, &s, 8, &img, on, NULL), RF_OK);
      if (!rft_same_image(img, ref)) fail_msg("dtype %d mode %d: image differs", t, mode);
      rf_image_close(&img);
      assert_int_equal(on[0].skipped_cells, 0); /* every cell holds a dot */
      assert_int_equal(on[0].rays, off[0].rays);
      if (mode == 1 && t == 0) u8_samples = on[0].samples;
      if (mode == 1 && t == 3) /* the NaN voxels' blocks are not skipped */
        assert_true(on[0].samples > u8_samples);
      if (4 * on[0].samples > 3 * off[0].samples) /* a quarter fewer at least */
        fail_msg("dtype %d mode %d: %llu samples skipping, %llu not", t, mode,
                 (unsigned long long)on[0].samples, (unsigned long long)off[0].samples);
      const int cells[] = {4, 8, 16};
      for (int i = 0; i < 6; i++) { /* the same bits whatever the path */
        s.workers = 1 + i % 3;
        s.cache_cells = i < 3 ? 2 : 100;
        s.fetch_ahead = (rf_fetch_ahead)(i % 3);
        assert_int_equal(rft_render_shm(v, &s, cells[i % 3], &img, on, NULL), RF_OK);
        if (!rft_same_image(img, ref))
          fail_msg("dtype %d mode %d path %d: image differs", t, mode, i);
        rf_image_close(&img);
      }
      s.workers = 2;
      s.cache_cells = 3;
      const char *store = rft_path("blocks.rfb");
      assert_int_equal(rft_store(store, v, 8, 2), RF_OK);
      assert_int_equal(rft_render_disk(store, &s, &img, on), RF_OK);
      if (!rft_same_image(img, ref)) fail_msg("dtype %d mode %d disk: image differs", t, mode);
      rf_image_close(&img);
      rf_image_close(&ref);
    }
    rf_volume_close(&v);
  }
  rf_tf_close(&tf);
  rft_scratch_close();
}

/* The two slabs of test_block_box_edges, its tf and its settings (shaded,
 * skipped, one frame, 97 x 61). */
static void box_edges_scene(rf_volume **vp, rf_tf **tfp, rf_render_settings *s) {
  rf_volume_info in = {{40, 24, 22}, {1, 1, 1}, RF_DTYPE_UINT8};
  assert_int_equal(rf_volume_create(vp, &in), RF_OK);
  uint8_t *d = rf_volume_data(*vp);
  for (int64_t k = 0; k < 22; k++)
    for (int64_t j = 0; j < 24; j++)
      for (int64_t i = 0; i < 40; i++)
        d[i + 40 * (j + 24 * k)] =
            i <= 13 || i >= 27 ? (uint8_t)(120 + 5 * ((i + 2 * j + 3 * k) % 9)) : 0;
  assert_int_equal(rf_tf_parse("ramp:0.05,0.9,0.03", tfp, NULL, 0), RF_OK);
  rf_tf_set_range(*tfp, 0, 200);
  rf_tf_prepare(*tfp, 0.5);
  base_settings(s, *tfp);
  s->width = 97, s->height = 61; /* odd, and large enough that the cells get masks */
  s->frames = 1;
  s->shading = 1;
  s->skip_empty = 1;
}

/* The box of a cell's non-empty blocks, at its edges: matter fills every
 * voxel with x <= 13 (the end of block 1 of the cells at x = 8 .. 15, whose
 * box starts at voxel 6) and with x >= 27 (the start of block 1 of the
 * cells at x = 24 .. 31: block 0's footprint ends at 26) with 120 .. 160,
 * nothing between, and the tf gives
 * any value above 10 some opacity, little enough that rays cross the
 * matter. So a shaded ray's last sample before leaving either box mostly
 * still has some, and one sample too few kept at either end of a box,
 * going +x or -x (azimuth 90 and 270) or slanted, changes the image. */
static void test_block_box_edges(void **state) {
  (void)state;
  rf_volume *v = NULL;
  rf_tf *tf = NULL;
  rf_render_settings s;
  box_edges_scene(&v, &tf, &s);
  const double views[][2] = {{90, 0}, {270, 0}, {90, 12}, {270, -20}, {35, 25}, {180, 60}};
  for (size_t i = 0; i < sizeof views / sizeof views[0]; i++) {
    s.camera.azimuth = views[i][0];
    s.camera.elevation = views[i][1];
    rf_image *ref = reference(v, &s), *img = NULL;
    rf_worker_stats pw[2], off[2];
    s.workers = 2;
    assert_int_equal(rft_render_shm(v, &s, 8, &img, pw, NULL), RF_OK);
    if (!rft_same_image(img, ref)) fail_msg("view %zu: image differs", i);
    rf_image_close(&img);
    s.skip_empty = 0;
    assert_int_equal(rft_render_shm(v, &s, 8, &img, off, NULL), RF_OK);
    s.skip_empty = 1;
    if (!rft_same_image(img, ref)) fail_msg("view %zu: image differs unskipped", i);
    rf_image_close(&img);
    if (pw[0].block_masks + pw[1].block_masks == 0) fail_msg("view %zu: no mask made", i);
    if (pw[0].samples + pw[1].samples >= off[0].samples + off[1].samples)
      fail_msg("view %zu: nothing skipped", i);
    rf_image_close(&ref);
  }
  rf_tf_close(&tf);
  rf_volume_close(&v);
}

/* The masked gradient field (the shaded lanes compute gradients only in a
 * cell's non-empty blocks) in every kernel variant the CPU runs: the volume
 * and views of test_block_box_edges, shaded and skipped, against the
 * reference, with RF_KERNEL naming each variant in turn. */
static void test_block_gradients_variants(void **state) {
  (void)state;
  rf_volume *v = NULL;
  rf_tf *tf = NULL;
  rf_render_settings s;
  box_edges_scene(&v, &tf, &s);
  s.workers = 2;
  char *saved = getenv("RF_KERNEL") ? strdup(getenv("RF_KERNEL")) : NULL;
  const double views[][2] = {{90, 0}, {35, 25}, {180, 60}};
  int ran = 0;
  for (int kv = 0; kv < rf__kernel_count(); kv++) {
    const rf__kernel *kern = rf__kernel_at(kv);
    if (!kern->supported()) continue;
    assert_int_equal(setenv("RF_KERNEL", kern->name, 1), 0);
    for (size_t i = 0; i < sizeof views / sizeof views[0]; i++) {
      s.camera.azimuth = views[i][0];
      s.camera.elevation = views[i][1];
      rf_image *ref = reference(v, &s), *img = NULL;
      rf_worker_stats pw[2];
      assert_int_equal(rft_render_shm(v, &s, 8, &img, pw, NULL), RF_OK);
      if (!rft_same_image(img, ref)) fail_msg("%s, view %zu: image differs", kern->name, i);
      if (pw[0].block_masks + pw[1].block_masks == 0) fail_msg("%s: no mask made", kern->name);
      rf_image_close(&img);
      rf_image_close(&ref);
    }
    ran++;
  }
  if (saved) assert_int_equal(setenv("RF_KERNEL", saved, 1), 0);
  else assert_int_equal(unsetenv("RF_KERNEL"), 0);
  free(saved);
  assert_true(ran >= 1);
  rf_tf_close(&tf);
  rf_volume_close(&v);
}

/* The threads of one render share their block masks: each cell's mask is
 * made once, by one worker, and every worker takes exactly the samples it
 * takes rendering alone (its own count still decides when it uses a mask),
 * so the image is the same. The dot volume of test_block_skipping_exact,
 * shaded, on a screen large enough that every worker alone wants every
 * cell's mask: shared, the workers make cells_total masks between them,
 * where alone each makes cells_total. */
static void test_block_masks_shared(void **state) {
  (void)state;
  rf_volume_info in = {{33, 30, 28}, {1, 1, 1}, RF_DTYPE_UINT8};
  rf_volume *v = NULL;
  assert_int_equal(rf_volume_create(&v, &in), RF_OK);
  uint8_t *d = rf_volume_data(v);
  for (int64_t k = 0; k < 28; k++)
    for (int64_t j = 0; j < 30; j++)
      for (int64_t i = 0; i < 33; i++)
        d[i + 33 * (j + 30 * k)] =
            i % 8 < 3 && j % 8 < 3 && k % 8 < 2 ? (uint8_t)(200 - 10 * (i % 8)) : 0;
  rf_tf *tf = NULL;
  assert_int_equal(rf_tf_parse("ramp:0.3,0.6,0.8", &tf, NULL, 0), RF_OK);
  rf_tf_set_range(tf, 0, 200);
  rf_tf_prepare(tf, 0.5);
  rf_render_settings s;
  base_settings(&s, tf);
  s.frames = 2;
  s.width = 160, s.height = 150;
  s.camera.azimuth = 35;
  s.camera.elevation = 25;
  s.shading = 1;
  s.skip_empty = 1;
  s.cache_cells = 4;
  for (int W = 2; W <= 3; W++) {
    s.workers = W;
    rf_shm *shm = NULL;
    assert_int_equal(rf_shm_create(&shm, v, 8, W, 1), RF_OK);
    const int64_t cells = rf_shm_grid(shm)->cells_total;
    rf_provider *pv[3] = {NULL, NULL, NULL};
    for (int w = 0; w < W; w++) {
      rf_shm_config cfg = {shm, w};
      assert_int_equal(rf_provider_open(&pv[w], &rf_shm_methods, &cfg), RF_OK);
    }
    rf_image *alone = NULL, *shared = NULL;
    assert_int_equal(rf_image_create(&alone, s.width, s.height, s.frames), RF_OK);
    assert_int_equal(rf_image_create(&shared, s.width, s.height, s.frames), RF_OK);
    rf_worker_stats one[3], thr[3];
    for (int w = 0; w < W; w++) {
      assert_int_equal(rf_worker_render(&s, pv[w], w, alone, &one[w]), RF_OK);
      if ((int64_t)one[w].block_masks != cells) /* the set-up: each alone wants every mask */
        fail_msg("W %d worker %d alone made %llu masks of %lld cells", W, w,
                 (unsigned long long)one[w].block_masks, (long long)cells);
    }
    assert_int_equal(rf_render_threads(&s, pv, shared, thr), RF_OK);
    assert_true(rft_same_image(alone, shared));
    uint64_t made = 0;
    for (int w = 0; w < W; w++) {
      assert_int_equal(thr[w].rays, one[w].rays);
      assert_int_equal(thr[w].samples, one[w].samples);
      made += thr[w].block_masks;
    }
    assert_int_equal(made, (uint64_t)cells);
    for (int w = 0; w < W; w++) rf_provider_close(&pv[w]);
    rf_image_close(&alone);
    rf_image_close(&shared);
    rf_shm_close(&shm);
  }
  rf_tf_close(&tf);
  rf_volume_close(&v);
}

/* Cells hidden behind an opaque wall are never requested: every ray that
 * could reach them has terminated before the request window gets there. */
static void test_occluded_cells_not_fetched(void **state) {
  (void)state;
  rf_volume_info in = {{32, 32, 32}, {1, 1, 1}, RF_DTYPE_UINT8};
  rf_volume *v = NULL;
  assert_int_equal(rf_volume_create(&v, &in), RF_OK);
  uint8_t *d = rf_volume_data(v);
  for (int k = 0; k < 32; k++)
    for (int j = 0; j < 32; j++)
      for (int i = 0; i < 32; i++) d[i + 32 * (j + 32 * k)] = j >= 4 && j < 8 ? 255 : j >= 14 ? 128 : 0;
  rf_tf *tf = NULL;
  assert_int_equal(rf_tf_parse("ramp:0.3,0.4,1", &tf, NULL, 0), RF_OK);
  rf_tf_set_range(tf, 0, 255);
  rf_tf_prepare(tf, 0.5);
  rf_render_settings s;
  base_settings(&s, tf);
  s.workers = 1;
  s.frames = 1;
  s.cache_cells = 2;
  s.camera.azimuth = 0; /* looking along +y: the wall first */
  s.camera.elevation = 0;
  s.camera.zoom = 1.6;  /* every ray meets the wall */
  rf_shm *shm = NULL;
  assert_int_equal(rf_shm_create(&shm, v, 4, 1, 1), RF_OK);
  const rf_grid *g = rf_shm_grid(shm);
  uint8_t *req = calloc((size_t)g->cells_total, 1);
  rf_image *img = NULL;
  rf_worker_stats pw[1];
  int held[1] = {0}, bad = 0;
  assert_int_equal(rf_image_create(&img, s.width, s.height, 1), RF_OK);
  assert_int_equal(render_fake(v, &s, 4, 1, 0, img, pw, held, &bad, req), RF_OK);
  int front = 0, behind = 0;
  for (int64_t c = 0; c < g->cells_total; c++) {
    int cc[3];
    rf_grid_cell_coords(g, c, cc);
    if (cc[1] == 1) front += req[c];
    if (cc[1] >= 4) behind += req[c];
  }
  assert_true(front > 0);
  assert_int_equal(behind, 0);
  assert_int_equal(pw[0].refetches, 0);
  assert_true(pw[0].wasted_fetches <= 2); /* at most the window's look-ahead */
  rf_image *ref = reference(v, &s);
  assert_true(rft_same_image(img, ref));
  /* on activation: the same cells in front, none behind, none wasted */
  s.fetch_ahead = RF_FETCH_AHEAD_NEVER;
  uint8_t *req2 = calloc((size_t)g->cells_total, 1);
  rf_image_close(&img);
  assert_int_equal(rf_image_create(&img, s.width, s.height, 1), RF_OK);
  assert_int_equal(render_fake(v, &s, 4, 1, 0, img, pw, held, &bad, req2), RF_OK);
  assert_true(rft_same_image(img, ref));
  assert_int_equal(bad, 0);
  assert_int_equal(pw[0].wasted_fetches, 0);
  assert_int_equal(pw[0].refetches, 0);
  for (int64_t c = 0; c < g->cells_total; c++) {
    int cc[3];
    rf_grid_cell_coords(g, c, cc);
    if (cc[1] >= 4) assert_int_equal(req2[c], 0);
    if (req2[c]) assert_int_equal(req[c], 1); /* a subset of what ahead fetched */
  }
  free(req2);
  free(req);
  rf_image_close(&img);
  rf_image_close(&ref);
  rf_shm_close(&shm);
  rf_tf_close(&tf);
  rf_volume_close(&v);
}

/* Fetching on activation (rf_fetch_ahead): shm's default, since its fetches
 * are immediate, and what never asks of any provider. The image is the
 * same in every mode; on activation the worker fetches exactly the cells a
 * ray samples (none wasted, none twice), with the same rays and samples as
 * ahead. A provider whose loads arrive late and out of order (the fake, no
 * RF_PROVIDER_CTL_IMMEDIATE) fetches ahead by default and on activation
 * when told never, keeping the protocol and at most C slots either way; a
 * cell behind an opaque wall is not fetched in either. */
static void test_fetch_on_activation(void **state) {
  fixture *f = *state;
  rf_render_settings s;
  base_settings(&s, f->tf);
  s.frames = 4;
  s.frames_per_phase = 2;
  rf_image *ref = reference(f->vol, &s);
  const int caches[] = {1, 3, 100000};
  for (int ci = 0; ci < 3; ci++)
    for (int workers = 1; workers <= 3; workers += 2) {
      rf_worker_stats pw[3][3];
      s.cache_cells = caches[ci];
      s.workers = workers;
      for (int m = 0; m < 3; m++) {
        s.fetch_ahead = (rf_fetch_ahead)m;
        rf_image *img = NULL;
        assert_int_equal(rft_render_shm(f->vol, &s, 4, &img, pw[m], NULL), RF_OK);
        if (!rft_same_image(img, ref)) fail_msg("shm, fetch-ahead %d: image differs", m);
        rf_image_close(&img);
        check_identity(pw[m], workers);
      }
      for (int w = 0; w < workers; w++) {
        const rf_worker_stats *a = &pw[RF_FETCH_AHEAD_AUTO][w], *y = &pw[RF_FETCH_AHEAD_ALWAYS][w],
                              *n = &pw[RF_FETCH_AHEAD_NEVER][w];
        assert_true(a->fetches == n->fetches && a->cells_needed == n->cells_needed &&
                    a->cache_hits == n->cache_hits);
        assert_int_equal(a->wasted_fetches, 0);
        assert_int_equal(a->refetches, 0);
        assert_int_equal(a->fetches, a->cells_needed);
        assert_true(a->rays == y->rays && a->samples == y->samples);
        /* ahead fetches every cell on activation's list, and maybe more */
        assert_true(y->fetches + y->cache_hits >= a->fetches + a->cache_hits);
        if (workers > 1) assert_true(a->fetches > 0);
      }
    }
  for (int m = 0; m < 3; m++) { /* late arrivals, C = 1 and 2 */
    for (int C = 1; C <= 2; C++) {
      s.fetch_ahead = (rf_fetch_ahead)m;
      s.cache_cells = C;
      s.workers = 2;
      rf_image *img = NULL;
      rf_worker_stats pw[2];
      int held[2] = {0, 0}, bad = 0;
      assert_int_equal(rf_image_create(&img, s.width, s.height, s.frames), RF_OK);
      assert_int_equal(render_fake(f->vol, &s, 4, 6, 0, img, pw, held, &bad, NULL), RF_OK);
      if (!rft_same_image(img, ref)) fail_msg("fake, fetch-ahead %d, C %d: image differs", m, C);
      assert_int_equal(bad, 0);
      check_identity(pw, 2);
      for (int w = 0; w < 2; w++) {
        assert_int_equal(pw[w].refetches, 0);
        assert_true(held[w] >= 1 && held[w] <= C);
        if (m == RF_FETCH_AHEAD_NEVER) assert_int_equal(pw[w].wasted_fetches, 0);
      }
      rf_image_close(&img);
    }
  }
  rf_image_close(&ref);
  char err[200];
  s.fetch_ahead = (rf_fetch_ahead)3;
  assert_int_equal(rf_render_settings_check(&s, err, sizeof err), RF_EINVAL);
  assert_string_equal(err, "unknown fetch-ahead mode 3 (0 auto, 1 always, 2 never)");
  s.fetch_ahead = (rf_fetch_ahead)-1;
  assert_int_equal(rf_render_settings_check(&s, err, sizeof err), RF_EINVAL);
}

/* A provider that fails mid-render ends the render with its error. */
static void test_provider_failure(void **state) {
  fixture *f = *state;
  rf_render_settings s;
  base_settings(&s, f->tf);
  s.workers = 1;
  for (int t = 0; t < 4; t++) {
    s.traversal = (rf_traversal)t;
    rf_image *img = NULL;
    rf_worker_stats pw[1];
    int held[1] = {0}, bad = 0;
    assert_int_equal(rf_image_create(&img, s.width, s.height, s.frames), RF_OK);
    assert_int_equal(render_fake(f->vol, &s, 4, 3, 9, img, pw, held, &bad, NULL), RF_EIO);
    rf_image_close(&img);
  }
}

/* A wave hook that makes the workers meet (as rf-render --wave does) must not
 * hang when one worker's provider fails: the failing worker calls it once
 * with layer -1 and the others are released. */
typedef struct meet {
  pthread_barrier_t b;
  int failed, calls;
} meet;

static int meet_hook(void *user, int worker, int phase, int f0, int layer, int layers) {
  meet *m = user;
  (void)worker, (void)phase, (void)f0, (void)layers;
  if (layer < 0) __atomic_store_n(&m->failed, 1, __ATOMIC_SEQ_CST);
  __atomic_add_fetch(&m->calls, 1, __ATOMIC_SEQ_CST);
  pthread_barrier_wait(&m->b);
  /* Read between the barriers: a worker can set the flag for the next round
   * only after everyone has read it for this one. */
  int failed = __atomic_load_n(&m->failed, __ATOMIC_SEQ_CST);
  pthread_barrier_wait(&m->b);
  return failed;
}

static void test_failure_releases_wave_hook(void **state) {
  fixture *f = *state;
  rf_render_settings s;
  base_settings(&s, f->tf);
  s.workers = 2;
  s.cache_cells = 2;
  meet m = {.failed = 0};
  assert_int_equal(pthread_barrier_init(&m.b, NULL, 2), 0);
  s.on_layer = meet_hook;
  s.user = &m;
  rf_shm *shm = NULL;
  assert_int_equal(rf_shm_create(&shm, f->vol, 4, 1, 1), RF_OK);
  int held[2] = {0, 0};
  rf_provider *pv[2] = {NULL, NULL};
  for (int w = 0; w < 2; w++) {
    fake_config cfg = {shm, 3, 2, w == 1 ? 40 : 0, NULL, &held[w], NULL};
    assert_int_equal(rf_provider_open(&pv[w], &fake_methods, &cfg), RF_OK);
  }
  rf_image *img = NULL;
  rf_worker_stats pw[2];
  assert_int_equal(rf_image_create(&img, s.width, s.height, s.frames), RF_OK);
  assert_int_equal(rf_render_threads(&s, pv, img, pw), RF_EIO); /* the cause, not the abort */
  assert_int_equal(m.failed, 1);
  assert_true(m.calls >= 2);
  for (int w = 0; w < 2; w++) rf_provider_close(&pv[w]);
  rf_image_close(&img);
  rf_shm_close(&shm);
  pthread_barrier_destroy(&m.b);
}

static void test_bad_settings(void **state) {
  fixture *f = *state;
  rf_render_settings s;
  char err[200];
  base_settings(&s, f->tf);
  assert_int_equal(rf_render_settings_check(&s, err, sizeof err), RF_OK);
  rf_render_settings t = s;
  t.width = 0;
  assert_int_equal(rf_render_settings_check(&t, err, sizeof err), RF_ERANGE);
  assert_non_null(strstr(err, "image size"));
  t = s;
  t.step = NAN;
  assert_int_equal(rf_render_settings_check(&t, err, sizeof err), RF_ERANGE);
  t = s;
  t.step = -1;
  assert_int_equal(rf_render_settings_check(&t, err, sizeof err), RF_ERANGE);
  t = s;
  t.cache_cells = 0;
  assert_int_equal(rf_render_settings_check(&t, err, sizeof err), RF_ERANGE);
  assert_non_null(strstr(err, "cache"));
  t = s;
  t.camera.elevation = 90;
  assert_int_equal(rf_render_settings_check(&t, err, sizeof err), RF_ERANGE);
  t = s;
  t.camera.zoom = INFINITY;
  assert_int_equal(rf_render_settings_check(&t, err, sizeof err), RF_ERANGE);
  t = s;
  t.tf = NULL;
  assert_int_equal(rf_render_settings_check(&t, err, sizeof err), RF_EINVAL);
  t = s;
  t.traversal = (rf_traversal)9;
  assert_int_equal(rf_render_settings_check(&t, err, sizeof err), RF_EINVAL);
  /* A worker index outside the team, an image of the wrong size. */
  rf_image *img = NULL;
  rf_worker_stats st;
  assert_int_equal(rf_image_create(&img, s.width + 1, s.height, s.frames), RF_OK);
  rf_shm *shm = NULL;
  assert_int_equal(rf_shm_create(&shm, f->vol, 8, 2, 1), RF_OK);
  rf_shm_config sc = {shm, 0};
  rf_provider *p = NULL;
  assert_int_equal(rf_provider_open(&p, &rf_shm_methods, &sc), RF_OK);
  assert_int_equal(rf_worker_render(&s, p, 0, img, &st), RF_EINVAL);
  assert_int_equal(rf_worker_render(&s, p, 2, img, &st), RF_EINVAL);
  rf_provider_close(&p);
  sc.worker = 2;
  assert_int_equal(rf_provider_open(&p, &rf_shm_methods, &sc), RF_EINVAL);
  assert_null(p);
  rf_shm_close(&shm);
  rf_image_close(&img);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_identical_parallel),
      cmocka_unit_test(test_identical_parallel_shaded),
      cmocka_unit_test(test_identical_perspective),
      cmocka_unit_test(test_identical_axis_views),
      cmocka_unit_test(test_identical_dtypes),
      cmocka_unit_test(test_thrashless_bounded),
      cmocka_unit_test(test_baselines_thrash),
      cmocka_unit_test(test_multiframe_phase),
      cmocka_unit_test(test_skipping_exact),
      cmocka_unit_test(test_block_skipping_exact),
      cmocka_unit_test(test_block_masks_shared),
      cmocka_unit_test(test_block_box_edges),
      cmocka_unit_test(test_block_gradients_variants),
      cmocka_unit_test(test_occluded_cells_not_fetched),
      cmocka_unit_test(test_fetch_on_activation),
      cmocka_unit_test(test_provider_failure),
      cmocka_unit_test(test_failure_releases_wave_hook),
      cmocka_unit_test(test_bad_settings),
  };
  return cmocka_run_group_tests(tests, setup, teardown);
}
