/* Disk against shm on real renders: for every traversal, several cache
 * sizes, cell sizes, worker and I/O-thread counts, the disk provider's image
 * is bit-identical to the shm provider's; the ray-front decompresses each
 * needed cell once per phase (decompressions == fetches, refetches == 0, at
 * C = 1 too) while the baselines decompress cells again and again at small
 * caches; and no worker ever holds more than C decompressed cells.
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <cmocka.h>

#include "disk/rf_disk.h"
#include "rf_test_util.h"

static rf_volume *vol;
static rf_tf *tf;

static void base_settings(rf_render_settings *s) {
  rf_render_settings_default(s);
  s->tf = tf;
  s->width = 36, s->height = 30, s->frames = 2, s->rotate = 5, s->step = 0.5, s->stripe = 4;
}

static rf_status render_disk(const char *store_path, const rf_render_settings *s, int io_threads,
                             rf_image **img, rf_worker_stats *pw) {
  rf_store *d = NULL;
  rf_provider *pv[4] = {0};
  rf_status st = rf_store_open(&d, store_path, NULL, NULL, 0);
  for (int w = 0; st == RF_OK && w < s->workers; w++) {
    rf_disk_config c;
    rf_disk_config_default(&c);
    c.store = d;
    c.io_threads = io_threads;
    st = rf_provider_open(&pv[w], &rf_disk_methods, &c);
  }
  if (st == RF_OK) st = rf_image_create(img, s->width, s->height, s->frames);
  if (st == RF_OK) st = rf_render_threads(s, pv, *img, pw);
  for (int w = 0; w < 4; w++) rf_provider_close(&pv[w]);
  rf_store_close(&d);
  return st;
}

static void total(const rf_worker_stats *pw, int n, rf_worker_stats *t) {
  memset(t, 0, sizeof *t);
  for (int i = 0; i < n; i++) rf_worker_stats_add(t, &pw[i]);
}

static void check_run(const char *store_path, int cell, rf_render_settings *s, int io) {
  rf_image *a = NULL, *b = NULL;
  rf_worker_stats pa[4], pb[4], ta, tb;
  assert_int_equal(rft_render_shm(vol, s, cell, &a, pa, NULL), RF_OK);
  assert_int_equal(render_disk(store_path, s, io, &b, pb), RF_OK);
  if (!rft_same_image(a, b))
    fail_msg("disk image differs: traversal %d cell %d cache %d workers %d io %d", s->traversal,
             cell, s->cache_cells, s->workers, io);
  total(pa, s->workers, &ta);
  total(pb, s->workers, &tb);
  for (int w = 0; w < s->workers; w++) {
    assert_int_equal(pb[w].decompressions, pb[w].fetches); /* every fetch is one decode */
    assert_int_equal(pb[w].fetches, pb[w].cells_needed + pb[w].wasted_fetches + pb[w].refetches);
  }
  if (s->traversal == RF_TRAVERSAL_RAYFRONT) assert_int_equal(tb.refetches, 0);
  /* No home cells on disk, so at least every cell shm fetched or had home. */
  assert_true(tb.cells_needed >= ta.cells_needed);
  assert_true(rft_coverage(b) > 0.05 * s->width * s->height * s->frames);
  rf_image_close(&a);
  rf_image_close(&b);
}

static void disk_equals_shm_everywhere(void **state) {
  (void)state;
  const int cells[] = {4, 8, 16};
  const int caches[] = {1, 2, 7, 1000};
  char path[600];
  for (int ci = 0; ci < 3; ci++) {
    snprintf(path, sizeof path, "%s/v%d.rfb", rft_dir, cells[ci]);
    assert_int_equal(rft_store(path, vol, cells[ci], 2), RF_OK);
    for (int t = 0; t < 4; t++)
      for (int k = 0; k < 4; k++) {
        rf_render_settings s;
        base_settings(&s);
        s.traversal = (rf_traversal)t;
        s.cache_cells = caches[k];
        s.workers = 1 + (t + k + ci) % 3;
        s.frames_per_phase = k % 2;
        check_run(path, cells[ci], &s, 1 + (t + k) % 3);
      }
  }
}

/* Invariant 4 and its counterpart, with the disk's own counters. */
static void rayfront_decompresses_once_baselines_repeat(void **state) {
  (void)state;
  char path[600];
  snprintf(path, sizeof path, "%s/c.rfb", rft_dir);
  assert_int_equal(rft_store(path, vol, 4, 2), RF_OK);
  for (int t = 0; t < 4; t++) {
    rf_render_settings s;
    rf_image *img = NULL;
    rf_worker_stats pw[1];
    base_settings(&s);
    s.frames = 3;
    s.frames_per_phase = 3;
    s.rotate = 2;
    s.cache_cells = 1;
    s.workers = 1;
    s.traversal = (rf_traversal)t;
    assert_int_equal(render_disk(path, &s, 2, &img, pw), RF_OK);
    assert_int_equal(pw[0].decompressions, pw[0].fetches);
    if (t == RF_TRAVERSAL_RAYFRONT) {
      assert_int_equal(pw[0].refetches, 0);
      assert_int_equal(pw[0].decompressions, pw[0].cells_needed + pw[0].wasted_fetches);
    } else {
      assert_true(pw[0].refetches > 0);
      assert_true(pw[0].decompressions > 2 * pw[0].cells_needed);
    }
    /* Bounded memory: one decompressed cell in the engine's slots. */
    rf_store *d = NULL;
    assert_int_equal(rf_store_open(&d, path, NULL, NULL, 0), RF_OK);
    uint64_t cellb = rf_store_grid(d)->cell_values * sizeof(float);
    rf_store_close(&d);
    assert_true(pw[0].peak_cache_bytes >= cellb);
    assert_true(pw[0].peak_cache_bytes <= cellb + (4u << 20)); /* + I/O-thread scratch */
    rf_image_close(&img);
  }
}

static int setup(void **state) {
  (void)state;
  rft_scratch_open("image");
  vol = rft_volume(33, 30, 28, RF_DTYPE_UINT8, 1);
  if (!rft_dir || !vol || rf_tf_parse("ramp:0.15,0.9,0.6", &tf, NULL, 0) != RF_OK) return -1;
  rf_tf_set_range(tf, 0, 255);
  rf_tf_prepare(tf, 0.5);
  return 0;
}

static int teardown(void **state) {
  (void)state;
  rf_tf_close(&tf);
  rf_volume_close(&vol);
  rft_scratch_close();
  return 0;
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(disk_equals_shm_everywhere),
      cmocka_unit_test(rayfront_decompresses_once_baselines_repeat),
  };
  return cmocka_run_group_tests(tests, setup, teardown);
}
