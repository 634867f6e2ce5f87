/* The light and its shadows (docs/design.md, "Light and shadows") under the
 * invariants of every other image: a shadowed image is bit-identical across
 * traversals, cell sizes, workers, stripes, caches, frames per phase,
 * skipping and providers (shm, disk), and equal to the unbricked reference
 * computing the same light grid; the light sweep is thrashless (no light
 * refetch, at C = 1 too) and loads no more cells than it samples; edge
 * lights (along an axis, straight down, steep) and odd volume sizes and
 * grid spacings hold the same. So does the light from a coarser level
 * (shadow_level), shm computing the level and disk reading it from the
 * store's pyramid. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#define RFT_TAG "test-shadows"
#include "disk/rf_disk.h"
#include "rayfront/renderer.h"
#include "rf_internal.h"
#include "rf_test_util.h"

static rf_volume *vol;
static rf_tf *tf;

static int setup(void **state) {
  return rft_setup_vol_tf(state, &vol, &tf, 30, 26, 34, RF_DTYPE_UINT8, "ramp:0.15,0.9,0.8", 0);
}

static int teardown(void **state) { return rft_teardown_vol_tf(state, &vol, &tf); }

static void base(rf_render_settings *s) {
  rf_render_settings_default(s);
  s->tf = tf;
  s->width = 32, s->height = 28, s->frames = 3, s->rotate = 40, s->step = 0.5;
  s->cache_cells = 4, s->workers = 2, s->stripe = 4;
  s->shadows = 1;
  s->light = 1;
  s->light_azimuth = -60;
  s->light_elevation = 45;
}

static rf_image *reference(const rf_volume *v, const rf_render_settings *s) {
  rf_image *ref = NULL;
  assert_int_equal(rf_image_create(&ref, s->width, s->height, s->frames), RF_OK);
  assert_int_equal(rf_render_reference(s, v, ref), RF_OK);
  assert_true(rft_coverage(ref) > 0.05 * s->width * s->height * s->frames);
  return ref;
}

/* The light sweep's own accounting: the workers split the nodes, each
 * node's light ray at one worker (the sum is one per node); per worker no
 * refetch and no load it did not sample. */
static void check_light(const rf_render_settings *s, const rf_worker_stats *pw, int64_t nodes) {
  uint64_t rays = 0;
  for (int w = 0; w < s->workers; w++) {
    rays += pw[w].light_rays;
    assert_int_equal(pw[w].light_refetches, 0);
    assert_true(pw[w].light_fetches <= pw[w].light_cells_needed);
    assert_int_equal(pw[w].fetches,
                     pw[w].cells_needed + pw[w].wasted_fetches + pw[w].refetches);
  }
  assert_int_equal(rays, (uint64_t)nodes);
}

/* Light-grid nodes of s: level L's dims (halved L times, rounding up),
 * nodes R / 2^L of its voxels apart. */
static int64_t nodes_of(const rf_volume *v, const rf_render_settings *s) {
  const rf_volume_info *in = rf_volume_get_info(v);
  const int L = s->shadow_level;
  const int res = (s->shadow_res ? s->shadow_res : RF_SHADOW_RES_DEFAULT) >> L;
  int64_t n = 1;
  for (int a = 0; a < 3; a++) {
    int64_t d = in->dims[a];
    for (int l = 0; l < L; l++) d = (d + 1) / 2;
    n *= (d - 1 + res - 1) / res + 1;
  }
  return n;
}

static void matrix(const rf_volume *v, rf_render_settings *s, int combos) {
  rf_image *ref = reference(v, s);
  static const int cells[] = {3, 4, 8, 16};
  static const int caches[] = {1, 4, 100000};
  static const int stripes[] = {1, 3, 8, 64};
  uint64_t rng = 777;
  for (int i = 0; i < combos; i++) {
    rf_render_settings t = *s;
    t.traversal = (rf_traversal)(i % 4);
    int cell = cells[(i / 4) % 4];
    t.workers = 1 + (int)(rf__splitmix64(&rng) % 3);
    t.stripe = stripes[rf__splitmix64(&rng) % 4];
    t.cache_cells = caches[rf__splitmix64(&rng) % 3];
    t.frames_per_phase = (int)(rf__splitmix64(&rng) % 3);
    t.skip_empty = (int)(rf__splitmix64(&rng) % 2);
    rf_image *img = NULL;
    rf_worker_stats pw[3];
    assert_int_equal(rft_render_shm(v, &t, cell, &img, pw, NULL), RF_OK);
    if (!rft_same_image(img, ref))
      fail_msg("shadowed image differs: traversal %d cell %d workers %d stripe %d cache %d "
               "fpp %d skip %d", t.traversal, cell, t.workers, t.stripe, t.cache_cells,
               t.frames_per_phase, t.skip_empty);
    check_light(&t, pw, nodes_of(v, s));
    if (t.traversal == RF_TRAVERSAL_RAYFRONT)
      for (int w = 0; w < t.workers; w++) assert_int_equal(pw[w].refetches, 0);
    rf_image_close(&img);
  }
  rf_image_close(&ref);
}

static void shaded_everywhere(void **state) {
  (void)state;
  rf_render_settings s;
  base(&s);
  s.shading = 1;
  matrix(vol, &s, 32);
}

static void unshaded_everywhere(void **state) {
  (void)state;
  rf_render_settings s;
  base(&s);
  s.camera.elevation = -30;
  s.camera.azimuth = 200;
  matrix(vol, &s, 24);
}

static void perspective_everywhere(void **state) {
  (void)state;
  rf_render_settings s;
  base(&s);
  s.shading = 1;
  s.camera.projection = RF_PROJECTION_PERSPECTIVE;
  s.camera.fov = 40;
  s.opacity_threshold = 0.8f;
  s.shadow_res = 3;
  matrix(vol, &s, 16);
}

/* Lights along an axis (rays in cell faces), straight down, steep and from
 * below; an odd volume size and odd light-grid spacings. */
static void edge_lights(void **state) {
  (void)state;
  static const double lights[][2] = {{0, 0}, {90, 0}, {180, 0}, {0, 90}, {33, 89.5}, {-120, -80}};
  rf_volume *odd = rft_volume(17, 23, 11, RF_DTYPE_UINT8, 1.0);
  assert_non_null(odd);
  for (size_t i = 0; i < sizeof lights / sizeof lights[0]; i++) {
    rf_render_settings s;
    base(&s);
    s.shading = (int)(i % 2);
    s.light_azimuth = lights[i][0];
    s.light_elevation = lights[i][1];
    s.shadow_res = 1 + (int)(i % 4); /* 1, 2, 3, 4 */
    matrix(i % 2 ? odd : vol, &s, 8);
  }
  rf_volume_close(&odd);
}

/* The light from a coarser level: levels 1 and 2 at spacings of 1 and 2
 * level voxels, shaded and not, an odd volume (levels of 9 x 12 x 6 and 5 x
 * 6 x 3 voxels) and edge lights, under the same matrix. */
static void coarse_levels_everywhere(void **state) {
  (void)state;
  static const double lights[][2] = {{-60, 45}, {90, 0}, {0, 90}, {200, -70}};
  rf_volume *odd = rft_volume(17, 23, 11, RF_DTYPE_UINT8, 1.0);
  assert_non_null(odd);
  for (int i = 0; i < 8; i++) {
    rf_render_settings s;
    base(&s);
    s.shadow_level = 1 + i % 2;
    s.shadow_res = (1 << s.shadow_level) * (1 + (i / 2) % 2);
    s.shading = (i / 4) % 2;
    s.light_azimuth = lights[i % 4][0];
    s.light_elevation = lights[i % 4][1];
    matrix(i % 3 == 2 ? odd : vol, &s, 12);
  }
  rf_volume_close(&odd);
}

/* At C = 1 the light sweep loads every non-home cell it samples exactly
 * once; the eye sweep stays thrashless. */
static void light_thrashless_cache_one(void **state) {
  (void)state;
  rf_render_settings s;
  base(&s);
  s.cache_cells = 1;
  s.frames = 6;
  s.rotate = 20;
  uint64_t one_worker_samples = 0;
  for (int run = 0; run < 6; run++) {
    const int workers = 1 + run % 3;
    s.shadow_level = run / 3; /* the light from level 0, then level 1 */
    s.workers = workers;
    rf_image *img = NULL;
    rf_worker_stats pw[3];
    assert_int_equal(rft_render_shm(vol, &s, 4, &img, pw, NULL), RF_OK);
    check_light(&s, pw, nodes_of(vol, &s));
    uint64_t samples = 0;
    for (int w = 0; w < workers; w++) {
      assert_int_equal(pw[w].light_fetches, pw[w].light_cells_needed);
      assert_int_equal(pw[w].refetches, 0);
      assert_true(pw[w].light_rays > 0 && pw[w].light_samples > 0); /* each has a share */
      if (workers > 1) assert_true(pw[w].light_fetches > 0);
      samples += pw[w].light_samples;
    }
    /* every segment is sampled once, at one worker, as one worker alone does */
    if (workers == 1) one_worker_samples = samples;
    assert_int_equal(samples, one_worker_samples);
    rf_image_close(&img);
  }
}

/* The disk provider (no home cells: every cell through the slots) renders
 * the shm provider's bits. */
static void disk_equals_shm(void **state) {
  (void)state;
  static const int cells[] = {4, 8};
  for (int ci = 0; ci < 2; ci++) {
    const char *path = rft_path(ci ? "v8.rfb" : "v4.rfb");
    assert_int_equal(rft_store(path, vol, cells[ci], 1), RF_OK);
    for (int cache = 1; cache <= 64; cache *= 8) {
      rf_render_settings s;
      base(&s);
      s.shading = ci;
      s.cache_cells = cache;
      s.workers = 1 + ci;
      rf_image *a = NULL, *b = NULL;
      rf_worker_stats pa[3], pb[3];
      assert_int_equal(rft_render_shm(vol, &s, cells[ci], &a, pa, NULL), RF_OK);
      assert_int_equal(rft_render_disk(path, &s, &b, pb), RF_OK);
      if (!rft_same_image(a, b)) fail_msg("disk differs: cell %d cache %d", cells[ci], cache);
      check_light(&s, pb, nodes_of(vol, &s));
      for (int w = 0; w < s.workers; w++) {
        assert_int_equal(pb[w].light_fetches, pb[w].light_cells_needed);
        assert_true(pb[w].light_fetches > 0);
      }
      rf_image_close(&a);
      rf_image_close(&b);
    }
    remove(path);
  }
}

/* The light from a coarser level read from the store's pyramid renders the
 * bits shm computes; a store without the level is refused with a line
 * naming it, before any load. */
static void coarse_levels_disk(void **state) {
  (void)state;
  const char *path = rft_path("lv.rfb"), *flat = rft_path("flat.rfb");
  rf_store_writer_settings ws;
  char err[512];
  rf_store_writer_settings_default(&ws);
  ws.cell = 8;
  ws.levels = RF_STORE_LEVELS_AUTO;
  assert_int_equal(rf_store_write_volume(path, vol, &ws, err, sizeof err), RF_OK);
  assert_int_equal(rft_store(flat, vol, 8, 1), RF_OK);
  for (int i = 0; i < 4; i++) {
    rf_render_settings s;
    base(&s);
    s.shading = i % 2;
    s.shadow_level = 1 + i / 2;
    s.shadow_res = 4;
    s.cache_cells = i % 2 ? 1 : 64;
    rf_image *a = NULL, *b = NULL;
    rf_worker_stats pa[3], pb[3];
    assert_int_equal(rft_render_shm(vol, &s, 8, &a, pa, NULL), RF_OK);
    assert_int_equal(rft_render_disk(path, &s, &b, pb), RF_OK);
    if (!rft_same_image(a, b)) fail_msg("disk differs at light level %d", s.shadow_level);
    check_light(&s, pb, nodes_of(vol, &s));
    uint64_t fa = 0, fb = 0;
    for (int w = 0; w < s.workers; w++) {
      assert_int_equal(pb[w].light_fetches, pb[w].light_cells_needed);
      fa += pa[w].light_fetches;
      fb += pb[w].light_fetches;
    }
    assert_true(fb > 0);
    assert_int_equal(fa, fb); /* no level cell is home at shm either */
    rf_image_close(&a);
    rf_image_close(&b);
  }
  /* no level 1 in the store */
  rf_render_settings s;
  base(&s);
  s.shadow_level = 1;
  rf_store *d = NULL;
  rf_provider *pv = NULL;
  assert_int_equal(rf_store_open(&d, flat, NULL, NULL, 0), RF_OK);
  rf_disk_config c;
  rf_disk_config_default(&c);
  c.store = d;
  assert_int_equal(rf_provider_open(&pv, &rf_disk_methods, &c), RF_OK);
  s.workers = 1;
  rf_image *img = NULL;
  rf_worker_stats pw;
  assert_int_equal(rf_image_create(&img, s.width, s.height, s.frames), RF_OK);
  assert_int_equal(rf_worker_render(&s, pv, 0, img, &pw), RF_ERANGE);
  assert_int_equal(pw.light_fetches + pw.fetches, 0);
  char line[512];
  rf_provider_last_error(pv, line, sizeof line);
  assert_non_null(strstr(line, "flat.rfb"));
  assert_non_null(strstr(line, "1 level"));
  rf_image_close(&img);
  rf_provider_close(&pv);
  rf_store_close(&d);
  remove(path);
  remove(flat);
}

/* Shadows darken: the shadowed image differs from the lit one and holds no
 * more light; the light alone, unshaded, changes nothing; the headlight's
 * images do not depend on the light's settings. */
static void shadows_darken(void **state) {
  (void)state;
  rf_render_settings s;
  base(&s);
  s.shading = 1;
  s.frames = 1;
  rf_image *sh = NULL, *lit = NULL, *plain = NULL, *plain2 = NULL;
  assert_int_equal(rft_render_shm(vol, &s, 8, &sh, NULL, NULL), RF_OK);
  s.shadows = 0;
  assert_int_equal(rft_render_shm(vol, &s, 8, &lit, NULL, NULL), RF_OK);
  assert_false(rft_same_image(sh, lit));
  double a = 0, b = 0;
  size_t n = (size_t)s.width * (size_t)s.height;
  for (size_t i = 0; i < n; i++)
    for (int c = 0; c < 3; c++) {
      a += rf_image_cframe(sh, 0)[4 * i + c];
      b += rf_image_cframe(lit, 0)[4 * i + c];
    }
  assert_true(a < b);
  /* unshaded: the light alone is no change, the headlight ignores it */
  s.shading = 0;
  assert_int_equal(rft_render_shm(vol, &s, 8, &plain, NULL, NULL), RF_OK);
  s.light = 0;
  s.light_azimuth = 10;
  assert_int_equal(rft_render_shm(vol, &s, 8, &plain2, NULL, NULL), RF_OK);
  assert_true(rft_same_image(plain, plain2));
  rf_image_close(&sh);
  rf_image_close(&lit);
  rf_image_close(&plain);
  rf_image_close(&plain2);
}

/* The auto light level by the largest axis: 0 up to 512 voxels, then one
 * level per doubling, capped. */
static void auto_level_by_size(void **state) {
  (void)state;
  static const struct {
    int64_t d[3];
    int level;
  } cases[] = {{{1, 1, 1}, 0},       {{512, 512, 512}, 0},   {{513, 2, 2}, 1},
               {{2, 1024, 2}, 1},    {{2, 2, 1025}, 2},      {{2048, 2048, 2048}, 2},
               {{2049, 1, 1}, 3},    {{197, 233, 189}, 0},   {{(int64_t)1 << 40, 1, 1}, 10}};
  for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++)
    if (rf_shadow_level_for(cases[i].d) != cases[i].level)
      fail_msg("%lld x %lld x %lld: level %d, not %d", (long long)cases[i].d[0],
               (long long)cases[i].d[1], (long long)cases[i].d[2],
               rf_shadow_level_for(cases[i].d), cases[i].level);
}

static void settings_checked(void **state) {
  (void)state;
  rf_render_settings s;
  char e[256];
  base(&s);
  assert_int_equal(rf_render_settings_check(&s, e, sizeof e), RF_OK);
  s.light_elevation = 90.5;
  assert_int_equal(rf_render_settings_check(&s, e, sizeof e), RF_ERANGE);
  assert_non_null(strstr(e, "light"));
  base(&s);
  s.shadow_res = 1025;
  assert_int_equal(rf_render_settings_check(&s, e, sizeof e), RF_ERANGE);
  assert_non_null(strstr(e, "shadow"));
  base(&s);
  s.shadow_level = -1;
  assert_int_equal(rf_render_settings_check(&s, e, sizeof e), RF_ERANGE);
  assert_non_null(strstr(e, "shadow level"));
  s.shadow_level = RF_SHADOW_LEVEL_MAX + 1;
  assert_int_equal(rf_render_settings_check(&s, e, sizeof e), RF_ERANGE);
  s.shadow_level = 3; /* the default spacing 4 is not a multiple of 8 */
  assert_int_equal(rf_render_settings_check(&s, e, sizeof e), RF_EINVAL);
  assert_non_null(strstr(e, "multiple"));
  s.shadow_res = 8;
  assert_int_equal(rf_render_settings_check(&s, e, sizeof e), RF_OK);
  assert_int_equal(sizeof(rf_render_settings) % 8, 0);
}

/* rf-render: the options, one clear line for a bad value, and the light
 * sweep's counters in the stats JSON. */
static void cli_options(void **state) {
  (void)state;
  const char *tool = rft_tool("rf-render");
  rft_outcome r;
  static const char *const bad[][2] = {{"--light=10,91", "--light"},
                                       {"--light=10", "--light"},
                                       {"--light=a,b", "--light"},
                                       {"--shadow-res=0", "--shadow-res"},
                                       {"--shadows=1", "--shadows"},
                                       {"--shadow-level=1", "--shadow-level"},
                                       {"--shadows --shadow-level=3", "--shadow-level"},
                                       {"--shadows --shadow-level=11", "--shadow-level"},
                                       {"--shadows --shadow-level=3 --shadow-res=8 --cell=12 "
                                        "--provider=mpi", "--cell"}};
  for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
    char args[256];
    snprintf(args, sizeof args, "--volume=D/none.nrrd %s", bad[i][0]);
    rft_exec(tool, args, rft_dir, &r);
    assert_int_equal(r.rc, 2);
    assert_non_null(strstr(r.err, bad[i][1]));
    assert_non_null(strchr(r.err, '\n'));
    assert_true(strchr(r.err, '\n')[1] == '\0'); /* one line */
  }
  assert_int_equal(rf_volume_write_nrrd(vol, rft_path("v.nrrd"), NULL, 0), RF_OK);
  rft_exec(tool,
           "--volume=D/v.nrrd --size=24 --cell=8 --workers=2 --cache=1 --shading "
           "--light=30,60 --shadows --shadow-res=3 --quiet --output=D/f.png --stats=D/s.json",
           rft_dir, &r);
  if (r.rc != 0) fail_msg("rf-render: %s", r.err);
  char text[16384];
  rft_slurp(rft_path("s.json"), text, sizeof text);
  assert_non_null(strstr(text, "\"light\""));
  assert_non_null(strstr(text, "\"refetches\": 0"));
  remove(rft_path("s.json"));
  remove(rft_path("f.png"));
  remove(rft_path("v.nrrd"));
}

/* One render of s through the lasting renderer r: its image equals a fresh
 * render's (shm, no cache) and the light sweep ran (1) or the grid kept from
 * before was used (0), at every worker. */
static void kept_render(rf_renderer *r, const rf_render_settings *s, int swept) {
  rf_image *got = NULL, *fresh = NULL;
  rf_worker_stats pw[2];
  char e[512];
  assert_int_equal(rf_image_create(&got, s->width, s->height, s->frames), RF_OK);
  assert_int_equal(rf_renderer_render(r, s, got, pw, e, sizeof e), RF_OK);
  assert_int_equal(rft_render_shm(vol, s, 8, &fresh, NULL, NULL), RF_OK);
  assert_true(rft_same_image(got, fresh));
  const int64_t nodes = nodes_of(vol, s);
  uint64_t rays = 0, samples = 0;
  for (int w = 0; w < s->workers; w++) {
    rays += pw[w].light_rays;
    samples += pw[w].light_samples;
  }
  assert_int_equal(rays, swept ? (uint64_t)nodes : 0); /* split between the workers */
  assert_true(swept ? samples > 0 : samples == 0);
  rf_image_close(&got);
  rf_image_close(&fresh);
}

/* A lasting renderer (the viewer's, Python's) keeps each worker's light
 * grid between renders: a new camera reuses it, and a change of anything it
 * depends on (light, its spacing, transfer function, step) sweeps again;
 * every image equals a fresh render's. */
static void light_kept_between_renders(void **state) {
  (void)state;
  rf_renderer_settings rs;
  rf_renderer *r = NULL;
  char e[512];
  rf_renderer_settings_default(&rs);
  rs.resident = vol;
  rs.cell = 8;
  rs.workers = 2;
  assert_int_equal(rf_renderer_open(&r, &rs, e, sizeof e), RF_OK);
  rf_render_settings s;
  base(&s);
  s.frames = 1;
  s.shading = 1;
  kept_render(r, &s, 1);
  s.camera.azimuth = 180; /* a new camera: the same light */
  s.camera.elevation = -89;
  kept_render(r, &s, 0);
  s.shadows = 0; /* no shadows: no grid needed, the kept one stays */
  rf_image *img = NULL;
  assert_int_equal(rf_image_create(&img, s.width, s.height, s.frames), RF_OK);
  assert_int_equal(rf_renderer_render(r, &s, img, NULL, e, sizeof e), RF_OK);
  rf_image_close(&img);
  s.shadows = 1;
  kept_render(r, &s, 0);
  s.light_azimuth = 120; /* a new light */
  kept_render(r, &s, 1);
  s.shadow_res = 3;
  kept_render(r, &s, 1);
  s.shadow_res = 4;
  s.shadow_level = 1; /* the light from level 1 */
  kept_render(r, &s, 1);
  kept_render(r, &s, 0);
  s.shadow_level = 2;
  kept_render(r, &s, 1);
  s.shadow_level = 0;
  kept_render(r, &s, 1);
  s.step = 0.4;
  kept_render(r, &s, 1);
  rf_tf *other = NULL;
  assert_int_equal(rf_tf_parse("ramp:0.3,0.8,0.6", &other, NULL, 0), RF_OK);
  double lo, hi;
  rf_tf_get_range(tf, &lo, &hi);
  rf_tf_set_range(other, lo, hi);
  assert_int_equal(rf_tf_prepare(other, s.step), RF_OK);
  s.tf = other; /* a new transfer function */
  kept_render(r, &s, 1);
  kept_render(r, &s, 0);
  rf_tf_close(&other);
  rf_renderer_close(&r);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(shaded_everywhere),   cmocka_unit_test(unshaded_everywhere),
      cmocka_unit_test(perspective_everywhere), cmocka_unit_test(edge_lights),
      cmocka_unit_test(light_thrashless_cache_one), cmocka_unit_test(disk_equals_shm),
      cmocka_unit_test(coarse_levels_everywhere), cmocka_unit_test(coarse_levels_disk),
      cmocka_unit_test(shadows_darken),      cmocka_unit_test(settings_checked),
      cmocka_unit_test(auto_level_by_size),
      cmocka_unit_test(cli_options),         cmocka_unit_test(light_kept_between_renders),
  };
  return cmocka_run_group_tests(tests, setup, teardown);
}
