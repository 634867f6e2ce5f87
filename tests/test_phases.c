/* rf_render_settings.on_phase and streamed images: rf_render_threads hands
 * each phase to the hook once every worker has finished it, in order, one
 * call at a time; the frames are then complete (equal to a render into a
 * plain image) and may be released, so a streamed image never holds more
 * than two phases' frames; a hook that fails aborts every worker. For the
 * ray-front (phase by phase) and the baselines (frame by frame). */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <cmocka.h>

#include "rf_test_util.h"

typedef struct hook_log {
  rf_image *img, *want;
  int calls, phase[64], first[64], n[64];
  int held_max, fail_at, frames_done;
} hook_log;

static int held_frames(rf_image *img) {
  int n = 0;
  for (int f = 0; f < rf_image_frames(img); f++) n += rf_image_frame(img, f) != NULL;
  return n;
}

static int on_phase(void *user, int phase, int first, int n) {
  hook_log *h = user;
  int held = held_frames(h->img);
  if (held > h->held_max) h->held_max = held;
  h->phase[h->calls] = phase, h->first[h->calls] = first, h->n[h->calls] = n;
  h->calls++;
  size_t px = (size_t)rf_image_width(h->img) * (size_t)rf_image_height(h->img) * 4;
  for (int f = first; f < first + n; f++) {
    assert_non_null(rf_image_frame(h->img, f));
    assert_memory_equal(rf_image_cframe(h->img, f), rf_image_cframe(h->want, f),
                        px * sizeof(float));
  }
  h->frames_done += n;
  rf_image_release_frames(h->img, first, n);
  return h->calls == h->fail_at;
}

static rf_status render_streamed(const rf_volume *vol, const rf_render_settings *s, int cell,
                                 hook_log *h) {
  rf_shm *shm = NULL;
  rf_provider *pv[4] = {0};
  rf_worker_stats pw[4];
  rf_status st = rf_shm_create(&shm, vol, cell, s->workers, s->seed);
  assert_int_equal(st, RF_OK);
  for (int w = 0; w < s->workers; w++) {
    rf_shm_config cfg = {shm, w};
    assert_int_equal(rf_provider_open(&pv[w], &rf_shm_methods, &cfg), RF_OK);
  }
  assert_int_equal(rf_image_create_streamed(&h->img, s->width, s->height, s->frames), RF_OK);
  assert_int_equal(held_frames(h->img), 0);
  st = rf_render_threads(s, pv, h->img, pw);
  for (int w = 0; w < s->workers; w++) rf_provider_close(&pv[w]);
  rf_shm_close(&shm);
  rf_image_close(&h->img);
  return st;
}

/* The tests' transfer function, over uint8 values, prepared for step 0.5. */
static rf_tf *ramp_tf(void) {
  rf_tf *tf = NULL;
  assert_int_equal(rf_tf_parse("ramp:0.15,0.9,0.6", &tf, NULL, 0), RF_OK);
  rf_tf_set_range(tf, 0, 255);
  rf_tf_prepare(tf, 0.5);
  return tf;
}

static void test_phases_handed_over(void **state) {
  (void)state;
  rf_volume *vol = rft_volume(30, 26, 34, RF_DTYPE_UINT8, 1.0);
  rf_tf *tf = ramp_tf();
  for (int t = 0; t < RF_TRAVERSAL_COUNT; t++)
    for (int workers = 1; workers <= 3; workers += 2) {
      rf_render_settings s;
      rf_render_settings_default(&s);
      s.tf = tf;
      s.width = 31, s.height = 27, s.frames = 7, s.rotate = 3, s.cache_cells = 3;
      s.workers = workers, s.stripe = 2, s.frames_per_phase = 2;
      s.traversal = (rf_traversal)t;
      hook_log h = {0};
      assert_int_equal(rft_render_shm(vol, &s, 8, &h.want, NULL, NULL), RF_OK);
      s.on_phase = on_phase;
      s.user = &h;
      assert_int_equal(render_streamed(vol, &s, 8, &h), RF_OK);
      assert_int_equal(h.calls, 4);
      for (int i = 0; i < 4; i++) {
        assert_int_equal(h.phase[i], i);
        assert_int_equal(h.first[i], 2 * i);
        assert_int_equal(h.n[i], i < 3 ? 2 : 1);
      }
      assert_int_equal(h.frames_done, 7);
      assert_true(h.held_max <= 4); /* two phases of two frames */
      /* A hook that fails aborts the render: no more calls. */
      hook_log bad = {0};
      bad.want = h.want;
      bad.fail_at = 2;
      s.user = &bad;
      assert_int_equal(render_streamed(vol, &s, 8, &bad), RF_EABORT);
      assert_int_equal(bad.calls, 2);
      rf_image_close(&h.want);
    }
  rf_tf_close(&tf);
  rf_volume_close(&vol);
}

/* rf_render_frame_rays is the rays counter frame by frame: at every
 * worker, summed over the frames, it equals what the render counted, for
 * axis views (rays in cell faces), 180 and 270 degrees, a steep elevation,
 * perspective from outside and from inside the volume, odd image sizes;
 * and an auto-phased render under a small ray budget makes the phases that
 * the count gives (rays that meet the volume, not every pixel). */
static void test_frame_rays(void **state) {
  (void)state;
  rf_volume *vol = rft_volume(21, 26, 17, RF_DTYPE_UINT8, 1.0);
  rf_tf *tf = ramp_tf();
  rf_grid g;
  assert_int_equal(rf_grid_init(&g, rf_volume_get_info(vol), 6), RF_OK);
  static const struct {
    double az, el, zoom, fov;
    int w, h;
  } views[] = {{0, 0, 1, 0, 32, 32},    {180, 0, 1.5, 0, 33, 19}, {270, 0, 0.7, 0, 17, 29},
               {90, 89.9, 1, 0, 24, 24}, {30, 20, 1, 40, 31, 23}, {200, -30, 8, 60, 25, 25},
               {45, 35, 0.4, 0, 40, 11}};
  for (size_t i = 0; i < sizeof views / sizeof views[0]; i++)
    for (int workers = 1; workers <= 3; workers++) {
      rf_render_settings s;
      rf_render_settings_default(&s);
      s.tf = tf;
      s.width = views[i].w, s.height = views[i].h, s.frames = 3, s.rotate = 40;
      s.camera.azimuth = views[i].az, s.camera.elevation = views[i].el;
      s.camera.zoom = views[i].zoom;
      if (views[i].fov > 0) {
        s.camera.projection = RF_PROJECTION_PERSPECTIVE;
        s.camera.fov = views[i].fov;
      }
      s.workers = workers, s.stripe = 1 + (int)i % 3;
      rf_image *img = NULL;
      rf_worker_stats pw[3];
      assert_int_equal(rft_render_shm(vol, &s, 6, &img, pw, NULL), RF_OK);
      int64_t most = 0;
      for (int w = 0; w < workers; w++) {
        int64_t sum = 0;
        for (int f = 0; f < s.frames; f++) {
          int64_t n = rf_render_frame_rays(&s, &g, w, f);
          assert_true(n >= 0);
          sum += n;
          most = n > most ? n : most;
        }
        if ((uint64_t)sum != pw[w].rays)
          fail_msg("view %zu, %d workers, worker %d: counted %lld rays, the render cast %llu", i,
                   workers, w, (long long)sum, (unsigned long long)pw[w].rays);
      }
      assert_int_equal(rf_render_most_frame_rays(&s, &g), most);
      rf_image_close(&img);
    }
  /* Auto phases: a budget of two frames of the counted rays at the busiest
   * worker. The view turns within one FTBL order, so phases of two. */
  rf_render_settings s;
  rf_render_settings_default(&s);
  s.tf = tf;
  s.width = s.height = 40, s.frames = 6, s.rotate = 0.5, s.workers = 2;
  int64_t most = rf_render_most_frame_rays(&s, &g);
  assert_true(most > 0 && most < 20 * 40); /* fewer than the worker's pixels */
  s.ray_budget_bytes = 2 * (uint64_t)most * rf_render_ray_bytes();
  int phase_of[6];
  assert_int_equal(rf_render_phases(&s, &g, phase_of), 3);
  for (int f = 0; f < 6; f++) assert_int_equal(phase_of[f], f / 2);
  rf_tf_close(&tf);
  rf_volume_close(&vol);
}

/* The hook field takes bytes from reserved[]: the struct keeps its size. */
static void test_settings_size(void **state) {
  (void)state;
  struct old_settings {
    int width, height, frames;
    rf_camera camera;
    double rotate, step;
    const rf_tf *tf;
    int shading, skip_empty;
    float opacity_threshold;
    rf_traversal traversal;
    int cache_cells, stripe, workers, frames_per_phase;
    uint64_t ray_budget_bytes, seed;
    rf_layer_hook on_layer;
    rf_progress_hook on_progress;
    void *user;
    const volatile int *cancel;
    char reserved[56];
  };
  assert_int_equal(sizeof(rf_render_settings), sizeof(struct old_settings));
}

/* A streamed image reuses a released frame's memory for the next hold
 * (rf_image_release_frames); the frame it gives is zero-filled all the
 * same, whoever wrote the memory before, and a frame held twice keeps its
 * pixels. */
static void test_streamed_reuse_zeroed(void **state) {
  (void)state;
  enum { W = 33, H = 17, F = 6 };
  rf_image *img = NULL;
  assert_int_equal(rf_image_create_streamed(&img, W, H, F), RF_OK);
  const size_t n = (size_t)W * H * 4;
  float *seen[F];
  for (int f = 0; f < F; f++) {
    assert_int_equal(rf_image_hold_frames(img, f, 1), RF_OK);
    float *p = rf_image_frame(img, f);
    assert_non_null(p);
    seen[f] = p;
    for (size_t i = 0; i < n; i++) assert_true(p[i] == 0.0f);
    for (size_t i = 0; i < n; i++) p[i] = (float)(f + 1);
    assert_int_equal(rf_image_hold_frames(img, f, 1), RF_OK); /* held already: kept */
    assert_ptr_equal(rf_image_frame(img, f), p);
    assert_true(p[n - 1] == (float)(f + 1));
    if (f > 0) rf_image_release_frames(img, f - 1, 1);
    if (f > 0) assert_null(rf_image_frame(img, f - 1));
  }
  /* the memory did go round: frame f + 2 got frame f's once released */
  int reused = 0;
  for (int f = 2; f < F; f++) reused += seen[f] == seen[f - 2];
  assert_true(reused > 0);
  rf_image_close(&img);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_phases_handed_over),
      cmocka_unit_test(test_streamed_reuse_zeroed),
      cmocka_unit_test(test_frame_rays),
      cmocka_unit_test(test_settings_size),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
