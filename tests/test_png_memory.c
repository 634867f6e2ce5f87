/* rf_rgba_encode_png: the bytes rf_rgba_write_png puts in a file, in memory,
 * for images of several shapes (odd sizes, clamping, NaN), and its refusals. */
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <cmocka.h>

#define RFT_TAG "test-png-memory"
#include "rf_test_util.h"

#include "rayfront/image.h"

static unsigned char *slurp(const char *path, size_t *len) {
  FILE *f = fopen(path, "rb");
  assert_non_null(f);
  fseek(f, 0, SEEK_END);
  long n = ftell(f);
  fseek(f, 0, SEEK_SET);
  unsigned char *b = malloc((size_t)n + 1);
  assert_non_null(b);
  assert_int_equal(fread(b, 1, (size_t)n, f), (size_t)n);
  fclose(f);
  *len = (size_t)n;
  return b;
}

static void test_same_bytes(void **state) {
  (void)state;
  static const int shapes[][2] = {{1, 1}, {7, 3}, {64, 64}, {257, 129}};
  for (size_t s = 0; s < sizeof shapes / sizeof shapes[0]; s++) {
    int w = shapes[s][0], h = shapes[s][1];
    float *px = malloc((size_t)w * h * 4 * sizeof *px);
    assert_non_null(px);
    for (size_t i = 0; i < (size_t)w * h * 4; i++)
      px[i] = i % 97 == 0 ? NAN : (float)((double)((i * 2654435761u) % 1200) / 1000.0 - 0.1);
    const char *path = rft_path("f.png");
    char e[256];
    assert_int_equal(rf_rgba_write_png(px, w, h, path, e, sizeof e), RF_OK);
    size_t flen = 0, mlen = 0;
    unsigned char *file = slurp(path, &flen), *mem = NULL;
    assert_int_equal(rf_rgba_encode_png(px, w, h, &mem, &mlen, e, sizeof e), RF_OK);
    assert_non_null(mem);
    assert_int_equal(mlen, flen);
    assert_memory_equal(mem, file, flen);
    free(mem);
    free(file);
    free(px);
    remove(path);
  }
}

static void test_refusals(void **state) {
  (void)state;
  float px[4] = {0, 0, 0, 1};
  unsigned char *png = (unsigned char *)px;
  size_t len = 7;
  char e[256] = "";
  assert_int_equal(rf_rgba_encode_png(NULL, 1, 1, &png, &len, e, sizeof e), RF_EINVAL);
  assert_null(png);
  assert_int_equal(len, 0);
  assert_true(strlen(e) > 0);
  assert_int_equal(rf_rgba_encode_png(px, 0, 1, &png, &len, NULL, 0), RF_EINVAL);
  assert_int_equal(rf_rgba_encode_png(px, 1, 1, NULL, &len, NULL, 0), RF_EINVAL);
  assert_int_equal(rf_rgba_encode_png(px, 1 << 30, 1 << 30, &png, &len, NULL, 0), RF_EOVERFLOW);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_same_bytes),
      cmocka_unit_test(test_refusals),
  };
  return cmocka_run_group_tests(tests, rft_setup, rft_teardown_empty);
}
