/* The lasting renderer (rayfront/renderer.h): opened once on a volume in
 * memory or a store, it renders any number of views with the bits of a
 * one-shot render and of the reference; it refuses settings that disagree
 * with how it was opened and back-ends that cannot run in a process; a
 * cancelled render returns RF_EABORT and leaves it usable; it keeps the
 * cells' empty-block masks while the tf calls the same ranges empty, with
 * the samples and bits of renders that make their own. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#define RFT_TAG "renderer"
#include "rf_internal.h"
#include "rf_test_util.h"

static rf_volume *vol;
static rf_tf *tf;

static int setup(void **state) {
  return rft_setup_vol_tf(state, &vol, &tf, 30, 26, 22, RF_DTYPE_UINT16, "ramp:0.1,0.8,0.6", 1);
}

static int teardown(void **state) { return rft_teardown_vol_tf(state, &vol, &tf); }

static void view(rf_render_settings *s, double az, double el) {
  rf_render_settings_default(s);
  s->tf = tf;
  s->width = 37;
  s->height = 29;
  s->step = 0.5;
  s->workers = 2;
  s->stripe = 3;
  s->cache_cells = 5;
  s->camera.azimuth = az;
  s->camera.elevation = el;
}

static void expect_reference(rf_renderer *r, const rf_render_settings *s) {
  rf_image *img = NULL, *ref = NULL;
  char e[512];
  assert_int_equal(rf_image_create(&img, s->width, s->height, s->frames), RF_OK);
  assert_int_equal(rf_image_create(&ref, s->width, s->height, s->frames), RF_OK);
  rf_status st = rf_renderer_render(r, s, img, NULL, e, sizeof e);
  if (st != RF_OK) fail_msg("render: %s", e);
  assert_int_equal(rf_render_reference(s, vol, ref), RF_OK);
  assert_true(rft_same_image(img, ref));
  assert_true(rft_coverage(img) > 10);
  rf_image_close(&img);
  rf_image_close(&ref);
}

static void renders_many_views(rf_renderer *r) {
  static const double v[][2] = {{0, 0}, {180, -80}, {270, 45}, {33, 12}};
  for (size_t i = 0; i < sizeof v / sizeof v[0]; i++) {
    rf_render_settings s;
    view(&s, v[i][0], v[i][1]);
    expect_reference(r, &s);
  }
}

/* A renderer on the volume in memory, two workers. */
static rf_renderer *open_resident(int cell) {
  rf_renderer *r = rft_renderer(vol, NULL, cell);
  assert_non_null(r);
  return r;
}

static void test_resident(void **state) {
  (void)state;
  rf_renderer *r = open_resident(8);
  assert_string_equal(rf_renderer_provider(r), "shm");
  assert_int_equal(rf_renderer_grid(r)->cell, 8);
  double lo, hi, vlo, vhi;
  rf_renderer_value_range(r, &lo, &hi);
  rf_volume_minmax(vol, &vlo, &vhi);
  assert_true(lo == vlo && hi == vhi);
  renders_many_views(r);
  rf_renderer_close(&r);
  assert_null(r);
  rf_renderer_close(&r); /* accepts NULL */
}

static void test_store(void **state) {
  (void)state;
  const char *path = rft_path("v.rfb");
  assert_int_equal(rft_store(path, vol, 8, 2), RF_OK);
  rf_renderer *r = rft_renderer(NULL, path, 16);
  assert_non_null(r);
  renders_many_views(r);
  rf_renderer_close(&r);
  rf_renderer_settings rs;
  rf_renderer_settings_default(&rs);
  rs.provider = "disk";
  rs.volume = path;
  rs.workers = 2;
  /* An explicit cell the store does not have. */
  char e[512];
  rs.cell = 16;
  rs.cell_given = 1;
  assert_int_equal(rf_renderer_open(&r, &rs, e, sizeof e), RF_EINVAL);
  assert_null(r);
  assert_non_null(strstr(e, "the store's cells are 8 voxels, not --cell=16"));
}

static void test_refusals(void **state) {
  (void)state;
  rf_renderer_settings rs;
  rf_renderer *r = NULL;
  char e[512];
  rf_renderer_settings_default(&rs);
  rs.resident = vol;
  rs.provider = "mpi";
  assert_int_equal(rf_renderer_open(&r, &rs, e, sizeof e), RF_EINVAL);
  assert_string_equal(e, "renderer: provider 'mpi' cannot run in this process");
  rs.provider = "tcp";
  assert_int_equal(rf_renderer_open(&r, &rs, e, sizeof e), RF_EINVAL);
  rs.provider = "disk";
  rs.resident = NULL;
  rs.volume = rft_path("missing.rfb");
  assert_int_not_equal(rf_renderer_open(&r, &rs, e, sizeof e), RF_OK);
  assert_non_null(strstr(e, "missing.rfb"));
  assert_null(r);

  r = open_resident(16);
  rf_render_settings s;
  rf_image *img = NULL;
  view(&s, 10, 10);
  assert_int_equal(rf_image_create(&img, s.width, s.height, 1), RF_OK);
  s.workers = 3;
  assert_int_equal(rf_renderer_render(r, &s, img, NULL, e, sizeof e), RF_EINVAL);
  assert_string_equal(e, "renderer: settings ask for 3 workers and seed 1; it was opened with 2 and 1");
  s.workers = 2;
  s.step = -1;
  assert_int_equal(rf_renderer_render(r, &s, img, NULL, e, sizeof e), RF_ERANGE);
  rf_image_close(&img);
  rf_renderer_close(&r);
}

/* A cancel flag already set stops every traversal at once; the renderer
 * then renders the next view as if nothing had happened. */
static void test_cancel(void **state) {
  (void)state;
  rf_renderer *r = open_resident(4);
  for (int t = 0; t < RF_TRAVERSAL_COUNT; t++) {
    rf_render_settings s;
    rf_image *img = NULL;
    char e[512];
    static volatile int stop = 1;
    view(&s, 40, 20);
    s.traversal = (rf_traversal)t;
    s.width = s.height = 64; /* more than 64 rays per worker: the baselines look */
    s.cancel = &stop;
    assert_int_equal(rf_image_create(&img, s.width, s.height, 1), RF_OK);
    assert_int_equal(rf_renderer_render(r, &s, img, NULL, e, sizeof e), RF_EABORT);
    assert_string_equal(e, "render cancelled");
    rf_image_close(&img);
    s.cancel = NULL;
    s.width = 37;
    s.height = 29;
    expect_reference(r, &s);
  }
  /* A cancel while no render runs is not lost: it stops the next render
   * (at once, RF_EABORT), and only that one. */
  rf_render_settings s;
  rf_image *img = NULL;
  char e[512];
  rf_worker_stats pw[4];
  view(&s, 0, 0);
  assert_int_equal(rf_image_create(&img, s.width, s.height, 1), RF_OK);
  rf_renderer_cancel(r);
  rf_renderer_cancel(r); /* twice is once */
  assert_int_equal(rf_renderer_render(r, &s, img, pw, e, sizeof e), RF_EABORT);
  assert_string_equal(e, "render cancelled");
  for (int w = 0; w < s.workers; w++) assert_true(pw[w].rays == 0 && pw[w].samples == 0);
  expect_reference(r, &s);
  /* Withdrawn before the render: nothing is cancelled. */
  rf_renderer_cancel(r);
  rf_renderer_cancel_clear(r);
  expect_reference(r, &s);
  rf_image_close(&img);
  rf_renderer_close(&r);
}

/* One render of view (az, el) with tf t: its image matches the reference,
 * and the masks made and samples taken summed over the workers. */
static void masked_render(rf_renderer *r, int workers, rf_tf *t, double az, double el,
                          uint64_t *masks, uint64_t *samples) {
  rf_render_settings s;
  rf_image *img = NULL, *ref = NULL;
  rf_worker_stats pw[2];
  char e[512];
  view(&s, az, el);
  s.tf = t;
  s.workers = workers;
  s.shading = 1; /* the masks serve the gradient field too */
  assert_int_equal(rf_image_create(&img, s.width, s.height, 1), RF_OK);
  assert_int_equal(rf_image_create(&ref, s.width, s.height, 1), RF_OK);
  if (rf_renderer_render(r, &s, img, pw, e, sizeof e) != RF_OK) fail_msg("render: %s", e);
  assert_int_equal(rf_render_reference(&s, vol, ref), RF_OK);
  assert_true(rft_same_image(img, ref));
  *masks = *samples = 0;
  for (int w = 0; w < workers; w++) {
    *masks += pw[w].block_masks;
    *samples += pw[w].samples;
  }
  rf_image_close(&img);
  rf_image_close(&ref);
}

static void test_masks_kept(void **state) {
  (void)state;
  rf_tf *other = NULL, *again = NULL;
  assert_int_equal(rf_tf_parse("ramp:0.3,0.8,0.6", &other, NULL, 0), RF_OK);
  assert_int_equal(rf_tf_parse("ramp:0.1,0.8,0.6", &again, NULL, 0), RF_OK);
  double lo, hi;
  rf_volume_minmax(vol, &lo, &hi);
  rf_tf_set_range(other, lo, hi);
  rf_tf_set_range(again, lo, hi);
  rf_tf_prepare(other, 0.5);
  rf_tf_prepare(again, 0.5); /* tf's twin, another object */
  static const double v[][2] = {{0, 0}, {180, -80}, {270, 89}, {33, 12}};
  for (int workers = 1; workers <= 2; workers++) {
    rf_renderer_settings rs;
    rf_renderer *r = NULL, *fresh = NULL;
    rf_renderer_settings_default(&rs);
    rs.resident = vol;
    rs.cell = 8;
    rs.workers = workers;
    assert_int_equal(rf_renderer_open(&r, &rs, NULL, 0), RF_OK);
    enum { NV = sizeof v / sizeof v[0] };
    uint64_t m, s, fm[NV], fs[NV];
    for (size_t i = 0; i < NV; i++) { /* what each view makes alone */
      assert_int_equal(rf_renderer_open(&fresh, &rs, NULL, 0), RF_OK);
      masked_render(fresh, workers, tf, v[i][0], v[i][1], &fm[i], &fs[i]);
      rf_renderer_close(&fresh);
      assert_true(fm[i] > 0);
    }
    /* Each view makes at most the masks it wants alone (none that an
     * earlier view made), with the same samples; the tf's twin counts as
     * the tf. Once every view ran, running them again makes none. */
    for (int pass = 0; pass < 2; pass++)
      for (size_t i = 0; i < NV; i++) {
        masked_render(r, workers, i % 2 ? again : tf, v[i][0], v[i][1], &m, &s);
        assert_int_equal(s, fs[i]);
        if (pass ? m != 0 : m > fm[i] || (i == 0 && m != fm[0]))
          fail_msg("%d workers, pass %d, view %zu: %llu masks made (alone %llu)", workers, pass,
                   i, (unsigned long long)m, (unsigned long long)fm[i]);
      }
    /* a tf that empties other ranges: masks made afresh, and again when
     * the first comes back (one set is kept) */
    masked_render(r, workers, other, v[0][0], v[0][1], &m, &s);
    assert_true(m > 0);
    masked_render(r, workers, tf, v[0][0], v[0][1], &m, &s);
    assert_int_equal(m, fm[0]);
    assert_int_equal(s, fs[0]);
    rf_renderer_close(&r);
  }
  rf_tf_close(&other);
  rf_tf_close(&again);
}

int main(void) {
  const struct CMUnitTest tests[] = {cmocka_unit_test(test_resident), cmocka_unit_test(test_store),
                                     cmocka_unit_test(test_refusals), cmocka_unit_test(test_cancel),
                                     cmocka_unit_test(test_masks_kept)};
  return cmocka_run_group_tests(tests, setup, teardown);
}
