/* Samples on cell faces (docs/design.md, Invariants 1 and 2): rays that run
 * along a face, the views random sampling misses. Odd image sizes put the
 * centre column's ray through the volume's centre, which lies on a cell
 * face for every cell size here; azimuth 180 and 270 leave sin/cos at about
 * 1e-16 rather than 0, and steep elevations tilt rays barely off a face.
 * Every such view must give the unbricked reference's bits at every cell
 * size, in both projections, through the ray-front and a baseline, and
 * without skipping with the same sample count. (|elevation| < 90 is the
 * camera's range.) */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include "rf_internal.h"
#include "rf_test_util.h"

/* The head phantom at 32^3 (its centre on a face of every cell size here). */
typedef struct fixture {
  rf_volume *vol;
  rf_tf *tf;
} fixture;

static fixture the_head;

static int setup(void **state) {
  const int64_t dims[3] = {32, 32, 32};
  rf_dataset head;
  *state = &the_head;
  if (rf_dataset_parse("head", &head) != RF_OK ||
      rf_dataset_volume(head, dims, &the_head.vol) != RF_OK ||
      rf_tf_parse("head", &the_head.tf, NULL, 0) != RF_OK)
    return -1;
  rf_tf_set_range(the_head.tf, 0, 255);
  rf_tf_prepare(the_head.tf, 0.5);
  return 0;
}

static int teardown(void **state) {
  (void)state;
  rf_volume_close(&the_head.vol);
  rf_tf_close(&the_head.tf);
  return 0;
}

static uint64_t samples(const rf_worker_stats *w, int n) {
  uint64_t s = 0;
  for (int i = 0; i < n; i++) s += w[i].samples;
  return s;
}

/* One view: the reference, then every cell size and two traversals. */
static void one_view(const fixture *f, rf_render_settings *s) {
  static const int cells[] = {4, 8, 16, 32};
  rf_image *ref = NULL;
  assert_int_equal(rf_image_create(&ref, s->width, s->height, s->frames), RF_OK);
  assert_int_equal(rf_render_reference(s, f->vol, ref), RF_OK);
  uint64_t want = 0;
  for (size_t c = 0; c < sizeof cells / sizeof cells[0]; c++)
    for (int t = 0; t < 2; t++) {
      rf_render_settings u = *s;
      u.traversal = t ? RF_TRAVERSAL_SCANLINE : RF_TRAVERSAL_RAYFRONT;
      rf_image *img = NULL;
      rf_worker_stats pw[2];
      assert_int_equal(rft_render_shm(f->vol, &u, cells[c], &img, pw, NULL), RF_OK);
      if (!rft_same_image(img, ref))
        fail_msg("az %g el %g %s %dx%d cell %d %s: image differs from the reference",
                 s->camera.azimuth, s->camera.elevation,
                 s->camera.projection == RF_PROJECTION_PERSPECTIVE ? "perspective" : "parallel",
                 s->width, s->height, cells[c], rf_traversal_name(u.traversal));
      uint64_t n = samples(pw, u.workers);
      if (want == 0) want = n;
      if (!u.skip_empty && n != want)
        fail_msg("az %g el %g cell %d %s: %llu samples, cell %d took %llu", s->camera.azimuth,
                 s->camera.elevation, cells[c], rf_traversal_name(u.traversal),
                 (unsigned long long)n, cells[0], (unsigned long long)want);
      rf_image_close(&img);
    }
  rf_image_close(&ref);
}

static void grazing(void **state, rf_projection proj, int w, int h) {
  const fixture *f = *state;
  static const double az[] = {0, 90, 180, 270};
  static const double el[] = {-89.99, -89.9, -85, -80, -45, 0, 45, 80, 85, 89.9, 89.99};
  for (size_t i = 0; i < sizeof az / sizeof az[0]; i++)
    for (size_t j = 0; j < sizeof el / sizeof el[0]; j++) {
      rf_render_settings s;
      rf_render_settings_default(&s);
      s.tf = f->tf, s.width = w, s.height = h, s.step = 0.5;
      s.workers = 2, s.stripe = 3, s.cache_cells = 8, s.skip_empty = 0;
      s.camera.projection = proj, s.camera.azimuth = az[i], s.camera.elevation = el[j];
      one_view(f, &s);
    }
}

static void test_parallel_odd(void **state) { grazing(state, RF_PROJECTION_PARALLEL, 65, 65); }
static void test_parallel_odd_wide(void **state) {
  grazing(state, RF_PROJECTION_PARALLEL, 33, 17);
}
static void test_perspective_odd(void **state) {
  grazing(state, RF_PROJECTION_PERSPECTIVE, 65, 65);
}
static void test_perspective_odd_wide(void **state) {
  grazing(state, RF_PROJECTION_PERSPECTIVE, 33, 17);
}

/* The reported case, shaded and with skipping as rf-render runs it by default. */
static void test_reported_view(void **state) {
  const fixture *f = *state;
  for (int shade = 0; shade < 2; shade++) {
    rf_render_settings s;
    rf_render_settings_default(&s);
    s.tf = f->tf;
    s.width = s.height = 65;
    s.step = 0.5;
    s.shading = shade;
    s.camera.azimuth = 180;
    s.camera.elevation = -80;
    one_view(f, &s);
  }
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_reported_view),
      cmocka_unit_test(test_parallel_odd),
      cmocka_unit_test(test_parallel_odd_wide),
      cmocka_unit_test(test_perspective_odd),
      cmocka_unit_test(test_perspective_odd_wide),
  };
  return cmocka_run_group_tests(tests, setup, teardown);
}
