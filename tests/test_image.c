/* Images: allocation and frames, and PNG output read back with libpng's
 * simplified API: exact bytes, row 0 at the top, clamping and rounding (and
 * rf_rgba_to_rgba8 giving the same bytes without a file), crash-safe writes that leave nothing behind on failure. */
#include <dirent.h>
#include <limits.h>
#include <math.h>
#include <png.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cmocka.h>

#define RFT_TAG "test-image"
#include "rf_test_util.h"

#include "rayfront/image.h"

static int dir_entries(void) {
  int n = 0;
  DIR *d = opendir(rft_dir);
  struct dirent *e;
  assert_non_null(d);
  while ((e = readdir(d)))
    if (strcmp(e->d_name, ".") && strcmp(e->d_name, "..")) n++;
  closedir(d);
  return n;
}

/* Read a PNG back as 8-bit RGBA; *w, *h its size; caller frees. */
static png_byte *read_png(const char *path, int *w, int *h) {
  png_image pi;
  memset(&pi, 0, sizeof pi);
  pi.version = PNG_IMAGE_VERSION;
  assert_true(png_image_begin_read_from_file(&pi, path));
  pi.format = PNG_FORMAT_RGBA;
  png_byte *px = malloc(PNG_IMAGE_SIZE(pi));
  assert_non_null(px);
  assert_true(png_image_finish_read(&pi, NULL, px, 0, NULL));
  *w = (int)pi.width;
  *h = (int)pi.height;
  png_image_free(&pi);
  return px;
}

static void test_create(void **state) {
  (void)state;
  rf_image *img = NULL;
  assert_int_equal(rf_image_create(&img, 7, 5, 3), RF_OK);
  assert_int_equal(rf_image_width(img), 7);
  assert_int_equal(rf_image_height(img), 5);
  assert_int_equal(rf_image_frames(img), 3);
  for (int f = 0; f < 3; f++) {
    const float *p = rf_image_cframe(img, f);
    assert_non_null(p);
    for (int i = 0; i < 7 * 5 * 4; i++) assert_true(p[i] == 0.0f);
  }
  assert_ptr_equal(rf_image_frame(img, 1), rf_image_cframe(img, 0) + 7 * 5 * 4);
  assert_null(rf_image_frame(img, 3));
  assert_null(rf_image_frame(img, -1));
  assert_null(rf_image_cframe(img, 3));
  rf_image_close(&img);
  assert_null(img);
  rf_image_close(&img);
  rf_image_close(NULL);

  img = (rf_image *)&img;
  assert_int_equal(rf_image_create(&img, 0, 5, 1), RF_EINVAL);
  assert_null(img);
  assert_int_equal(rf_image_create(&img, 5, -1, 1), RF_EINVAL);
  assert_int_equal(rf_image_create(&img, 5, 5, 0), RF_EINVAL);
  assert_int_equal(rf_image_create(NULL, 5, 5, 1), RF_EINVAL);
  assert_int_equal(rf_image_create(&img, INT_MAX, INT_MAX, INT_MAX), RF_EOVERFLOW);
  assert_null(img);
}

static png_byte expect_byte(float v) {
  if (!(v > 0)) return 0;
  if (v >= 1) return 255;
  return (png_byte)floor((double)v * 255 + 0.5);
}

static void test_png_roundtrip(void **state) {
  (void)state;
  enum { W = 5, H = 3 };
  rf_image *img = NULL;
  assert_int_equal(rf_image_create(&img, W, H, 2), RF_OK);
  float *px = rf_image_frame(img, 1);
  /* Colour channels only (every 4th value is alpha, written as 255). */
  const float special[] = {-1.0f, 2.0f, 1.0f, 0.3f, NAN, INFINITY, 0.5f,
                           0.7f,  1.0f / 255, 0.5f / 255, 0.49f / 255, 0.1f};
  for (int i = 0; i < W * H * 4; i++)
    px[i] = i < 12 ? special[i] : (float)((i * 37) % 256) / 255.0f + 0.001f * (float)(i % 3);
  px[4 * (W * H - 1) + 0] = 0.25f; /* bottom-right red */
  char path[600];
  snprintf(path, sizeof path, "%s/f.png", rft_dir);
  char e[256] = "";
  assert_int_equal(rf_image_write_png(img, 1, path, e, sizeof e), RF_OK);
  assert_int_equal(dir_entries(), 1); /* no temporary left */
  int w, h;
  png_byte *got = read_png(path, &w, &h);
  assert_int_equal(w, W);
  assert_int_equal(h, H);
  for (int i = 0; i < W * H * 4; i++) {
    unsigned want = i % 4 == 3 ? 255u : expect_byte(px[i]);
    if (got[i] != want) fail_msg("byte %d: %u, want %u (v=%g)", i, got[i], want, (double)px[i]);
  }
  /* Spot checks of the rule itself, row 0 at the top. */
  assert_int_equal(got[0], 0);   /* -1 */
  assert_int_equal(got[1], 255); /* 2 */
  assert_int_equal(got[3], 255); /* alpha: opaque, composited over black */
  assert_int_equal(got[4], 0);   /* NaN */
  assert_int_equal(got[5], 255); /* inf */
  assert_int_equal(got[6], 128); /* 0.5 -> 127.5 rounds up */
  assert_int_equal(got[8], 1);
  assert_int_equal(got[9], 1);   /* 0.5/255 rounds up */
  assert_int_equal(got[10], 0);
  assert_int_equal(got[4 * (W * H - 1)], 64); /* last pixel of the last row */
  /* The conversion alone gives the file's bytes. */
  uint8_t rgba8[W * H * 4];
  memset(rgba8, 7, sizeof rgba8);
  assert_int_equal(rf_rgba_to_rgba8(px, W * H, rgba8), RF_OK);
  assert_memory_equal(rgba8, got, sizeof rgba8);
  assert_int_equal(rf_rgba_to_rgba8(NULL, 1, rgba8), RF_EINVAL);
  assert_int_equal(rf_rgba_to_rgba8(px, 1, NULL), RF_EINVAL);
  free(got);
  unlink(path);

  /* Frame 0 is still all zero, through the bare-buffer entry point. */
  assert_int_equal(rf_rgba_write_png(rf_image_cframe(img, 0), W, H, path, e, sizeof e), RF_OK);
  got = read_png(path, &w, &h);
  for (int i = 0; i < W * H * 4; i++) assert_int_equal(got[i], i % 4 == 3 ? 255 : 0);
  free(got);
  unlink(path);
  rf_image_close(&img);
}

static void test_png_fail(void **state) {
  (void)state;
  rf_image *img = NULL;
  assert_int_equal(rf_image_create(&img, 4, 4, 1), RF_OK);
  char path[600], e[256] = "";
  snprintf(path, sizeof path, "%s/no-such-dir/f.png", rft_dir);
  assert_int_equal(rf_image_write_png(img, 0, path, e, sizeof e), RF_EWRITE);
  assert_non_null(strstr(e, "no-such-dir/f.png"));
  assert_null(strchr(e, '\n'));
  assert_int_equal(dir_entries(), 0);
  snprintf(path, sizeof path, "%s/f.png", rft_dir);
  e[0] = '\0';
  assert_int_equal(rf_image_write_png(img, 1, path, e, sizeof e), RF_EINVAL);
  assert_true(strlen(e) > 0);
  assert_int_equal(rf_image_write_png(img, 0, "", NULL, 0), RF_EINVAL);
  assert_int_equal(rf_rgba_write_png(NULL, 4, 4, path, NULL, 0), RF_EINVAL);
  assert_int_equal(rf_rgba_write_png(rf_image_cframe(img, 0), 0, 4, path, NULL, 0), RF_EINVAL);
  /* A directory in the way: the rename fails and the temporary is removed. */
  assert_int_equal(mkdir(path, 0700), 0);
  assert_int_equal(rf_image_write_png(img, 0, path, e, sizeof e), RF_EWRITE);
  assert_int_equal(dir_entries(), 1);
  rmdir(path);
  assert_int_equal(dir_entries(), 0);
  rf_image_close(&img);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_create),
      cmocka_unit_test(test_png_roundtrip),
      cmocka_unit_test(test_png_fail),
  };
  return cmocka_run_group_tests(tests, rft_setup, rft_teardown_empty);
}
