/* Tests of volume.h apart from the readers: voxel types, info validation,
 * the rf_volume object and its accessors, and rf_volume_write_nrrd (bit-exact
 * round trip through rf_volume_read for every type, the header it writes,
 * crash-safe failure). Files go under a fresh mkdtemp directory. */
#define _GNU_SOURCE
#include <dirent.h>
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <cmocka.h>

#include "rayfront/rayfront.h"
#define RFT_TAG "volume"
#include "rf_test_util.h"

static int dir_entries(void) {
  DIR *d = opendir(rft_dir);
  int n = 0;
  struct dirent *e;
  assert_non_null(d);
  while ((e = readdir(d)))
    if (e->d_name[0] != '.') n++;
  closedir(d);
  return n;
}

static rf_volume_info make_info(int64_t x, int64_t y, int64_t z, rf_dtype t) {
  rf_volume_info in = {{x, y, z}, {1, 1, 1}, t};
  return in;
}

static void test_dtypes(void **state) {
  (void)state;
  static const struct {
    rf_dtype t;
    size_t size;
    const char *name, *alias;
  } want[] = {{RF_DTYPE_UINT8, 1, "uint8", "uchar"},
              {RF_DTYPE_UINT16, 2, "uint16", "ushort"},
              {RF_DTYPE_INT16, 2, "int16", "short"},
              {RF_DTYPE_FLOAT32, 4, "float32", "float"}};
  rf_dtype t;
  for (size_t i = 0; i < 4; i++) {
    assert_int_equal(rf_dtype_size(want[i].t), want[i].size);
    assert_string_equal(rf_dtype_name(want[i].t), want[i].name);
    assert_int_equal(rf_dtype_parse(want[i].name, &t), RF_OK);
    assert_int_equal(t, want[i].t);
    assert_int_equal(rf_dtype_parse(want[i].alias, &t), RF_OK);
    assert_int_equal(t, want[i].t);
  }
  assert_int_equal(rf_dtype_size((rf_dtype)0), 0);
  assert_null(rf_dtype_name((rf_dtype)99));
  assert_int_equal(rf_dtype_parse("double", &t), RF_EDTYPE);
  assert_int_equal(rf_dtype_parse("", &t), RF_EDTYPE);
  assert_int_equal(rf_dtype_parse("UINT8", &t), RF_EDTYPE);
  assert_int_equal(rf_dtype_parse(NULL, &t), RF_EINVAL);
}

static void test_info_check(void **state) {
  (void)state;
  rf_volume_info in = make_info(2, 3, 4, RF_DTYPE_UINT16);
  assert_int_equal(rf_volume_info_check(&in), RF_OK);
  assert_int_equal(rf_volume_info_check(NULL), RF_EINVAL);
  in.dims[1] = 0;
  assert_int_equal(rf_volume_info_check(&in), RF_ERANGE);
  in.dims[1] = -5;
  assert_int_equal(rf_volume_info_check(&in), RF_ERANGE);
  in = make_info(4294967296LL, 4294967296LL, 4294967296LL, RF_DTYPE_UINT8);
  assert_int_equal(rf_volume_info_check(&in), RF_EOVERFLOW);
  in = make_info(1LL << 31, 1LL << 31, 1, RF_DTYPE_FLOAT32); /* 2^64 bytes */
  assert_int_equal(rf_volume_info_check(&in), RF_EOVERFLOW);
  in = make_info(1LL << 30, 1LL << 30, 5, RF_DTYPE_UINT8); /* above 2^62 */
  assert_int_equal(rf_volume_info_check(&in), RF_EOVERFLOW);
  in = make_info(1LL << 30, 1LL << 30, 1, RF_DTYPE_FLOAT32); /* 2^62 exactly: the limit */
  assert_int_equal(rf_volume_info_check(&in), RF_OK);
  in = make_info(2, 2, 2, (rf_dtype)17);
  assert_int_equal(rf_volume_info_check(&in), RF_EDTYPE);
  const double bad[] = {0, -1, NAN, INFINITY, -INFINITY};
  for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
    in = make_info(2, 2, 2, RF_DTYPE_UINT8);
    in.spacing[i % 3] = bad[i];
    assert_int_equal(rf_volume_info_check(&in), RF_ERANGE);
  }
}

static void test_create_and_access(void **state) {
  (void)state;
  rf_volume_info in = make_info(3, 4, 5, RF_DTYPE_INT16);
  in.spacing[1] = 0.25;
  rf_volume *v = NULL;
  assert_int_equal(rf_volume_create(&v, &in), RF_OK);
  const rf_volume_info *got = rf_volume_get_info(v);
  assert_memory_equal(got->dims, in.dims, sizeof in.dims);
  assert_memory_equal(got->spacing, in.spacing, sizeof in.spacing);
  assert_int_equal(got->dtype, in.dtype);
  int16_t *d = rf_volume_data(v);
  assert_ptr_equal(rf_volume_cdata(v), d);
  for (int i = 0; i < 60; i++) assert_int_equal(d[i], 0);
  for (int i = 0; i < 60; i++) d[i] = (int16_t)(i * 13 - 300);
  assert_true(rf_volume_value(v, 2, 3, 4) == d[59]);
  assert_true(rf_volume_value(v, 1, 2, 3) == d[1 + 3 * (2 + 4 * 3)]);
  assert_true(rf_volume_value(v, -7, 0, 0) == d[0]);    /* clamped */
  assert_true(rf_volume_value(v, 99, 99, 99) == d[59]); /* clamped */
  double lo, hi;
  rf_volume_minmax(v, &lo, &hi);
  assert_true(lo == -300 && hi == 59 * 13 - 300);
  rf_volume_close(&v);
  assert_null(v);
  rf_volume_close(&v);
  rf_volume_close(NULL);

  in = make_info(0, 1, 1, RF_DTYPE_UINT8);
  v = (rf_volume *)(uintptr_t)1;
  assert_int_equal(rf_volume_create(&v, &in), RF_ERANGE);
  assert_null(v);
  assert_int_equal(rf_volume_create(&v, NULL), RF_EINVAL);
  assert_int_equal(rf_volume_create(NULL, &in), RF_EINVAL);
}

static void test_minmax_float_nan(void **state) {
  (void)state;
  rf_volume_info in = make_info(4, 1, 1, RF_DTYPE_FLOAT32);
  rf_volume *v = NULL;
  double lo, hi;
  assert_int_equal(rf_volume_create(&v, &in), RF_OK);
  float *f = rf_volume_data(v);
  f[0] = NAN, f[1] = -2.5f, f[2] = NAN, f[3] = 7.0f;
  rf_volume_minmax(v, &lo, &hi);
  assert_true(lo == -2.5 && hi == 7.0);
  for (int i = 0; i < 4; i++) f[i] = NAN;
  rf_volume_minmax(v, &lo, &hi);
  assert_true(lo == 0 && hi == 0);
  rf_volume_close(&v);
}

static void test_hints_default(void **state) {
  (void)state;
  rf_read_hints h;
  memset(&h, 0x5A, sizeof h);
  rf_read_hints_default(&h);
  assert_int_equal(h.have_dims, 0);
  assert_int_equal(h.have_dtype, 0);
  assert_int_equal(h.have_spacing, 0);
  for (int a = 0; a < 3; a++) assert_true(h.spacing[a] == 1.0);
  for (size_t i = 0; i < sizeof h.reserved; i++) assert_int_equal(h.reserved[i], 0);
}

/* A volume of type t with every byte pattern varied (floats include
 * negative, tiny and huge values). */
static rf_volume *patterned(rf_dtype t, int64_t x, int64_t y, int64_t z) {
  rf_volume_info in = make_info(x, y, z, t);
  in.spacing[0] = 0.1, in.spacing[1] = 1.0 / 3, in.spacing[2] = 2.5e-3;
  rf_volume *v = NULL;
  assert_int_equal(rf_volume_create(&v, &in), RF_OK);
  unsigned char *b = rf_volume_data(v);
  size_t n = (size_t)(x * y * z) * rf_dtype_size(t);
  uint64_t s = 42;
  for (size_t i = 0; i < n; i++) {
    s = s * 6364136223846793005ull + 1442695040888963407ull;
    b[i] = (unsigned char)(s >> 56);
  }
  if (t == RF_DTYPE_FLOAT32) /* no NaN payloads: keep exponent below all-ones */
    for (size_t i = 0; i < n / 4; i++) b[4 * i + 3] &= 0x7e;
  return v;
}

static void test_write_read_roundtrip(void **state) {
  (void)state;
  const rf_dtype types[] = {RF_DTYPE_UINT8, RF_DTYPE_UINT16, RF_DTYPE_INT16, RF_DTYPE_FLOAT32};
  for (size_t i = 0; i < 4; i++) {
    rf_volume *v = patterned(types[i], 7, 5, 3), *r = NULL;
    char err[256] = "";
    assert_int_equal(rf_volume_write_nrrd(v, rft_path("rt.nrrd"), err, sizeof err), RF_OK);
    assert_int_equal(rf_volume_read(rft_path("rt.nrrd"), NULL, &r, err, sizeof err), RF_OK);
    const rf_volume_info *a = rf_volume_get_info(r), *b = rf_volume_get_info(v);
    assert_int_equal(a->dtype, b->dtype);
    assert_memory_equal(a->dims, b->dims, sizeof a->dims);
    assert_memory_equal(a->spacing, b->spacing, sizeof a->spacing); /* %.17g is exact */
    assert_memory_equal(rf_volume_cdata(r), rf_volume_cdata(v),
                        7 * 5 * 3 * rf_dtype_size(types[i]));
    rf_volume_close(&v);
    rf_volume_close(&r);
  }
  assert_int_equal(dir_entries(), 1); /* no temporary left behind */
  remove(rft_path("rt.nrrd"));
}

/* The header is plain NRRD: magic, type, sizes, spacings, little-endian. */
static void test_write_header(void **state) {
  (void)state;
  rf_volume *v = patterned(RF_DTYPE_UINT16, 4, 3, 2);
  char text[1024] = "";
  assert_int_equal(rf_volume_write_nrrd(v, rft_path("h.nrrd"), NULL, 0), RF_OK);
  FILE *f = fopen(rft_path("h.nrrd"), "rb");
  assert_non_null(f);
  size_t n = fread(text, 1, sizeof text - 1, f);
  fclose(f);
  assert_true(n > 4 * 3 * 2 * 2);
  assert_memory_equal(text, "NRRD0004\n", 9);
  assert_non_null(strstr(text, "\ntype: uint16\n"));
  assert_non_null(strstr(text, "\ndimension: 3\n"));
  assert_non_null(strstr(text, "\nsizes: 4 3 2\n"));
  assert_non_null(strstr(text, "\nendian: little\n"));
  assert_non_null(strstr(text, "\nencoding: raw\n\n"));
  char *data = strstr(text, "\n\n") + 2;
  assert_int_equal((size_t)(text + n - data), 4 * 3 * 2 * 2);
  const uint16_t *vox = rf_volume_cdata(v);
  assert_int_equal((unsigned char)data[0], vox[0] & 0xff); /* little-endian on disk */
  assert_int_equal((unsigned char)data[1], vox[0] >> 8);
  rf_volume_close(&v);
  remove(rft_path("h.nrrd"));
}

static void test_write_failures(void **state) {
  (void)state;
  rf_volume *v = patterned(RF_DTYPE_UINT8, 2, 2, 2);
  char err[256] = "";
  assert_int_equal(rf_volume_write_nrrd(v, rft_path("no/such/dir/x.nrrd"), err, sizeof err),
                   RF_EWRITE);
  assert_non_null(strstr(err, "x.nrrd"));
  assert_int_equal(rf_volume_write_nrrd(NULL, rft_path("x.nrrd"), err, sizeof err), RF_EINVAL);
  assert_int_equal(rf_volume_write_nrrd(v, NULL, err, sizeof err), RF_EINVAL);
  assert_int_equal(dir_entries(), 0);
  /* rewriting replaces the old file whole */
  assert_int_equal(rf_volume_write_nrrd(v, rft_path("x.nrrd"), err, sizeof err), RF_OK);
  rf_volume *big = patterned(RF_DTYPE_FLOAT32, 9, 9, 9), *r = NULL;
  assert_int_equal(rf_volume_write_nrrd(big, rft_path("x.nrrd"), err, sizeof err), RF_OK);
  assert_int_equal(rf_volume_read(rft_path("x.nrrd"), NULL, &r, err, sizeof err), RF_OK);
  assert_memory_equal(rf_volume_cdata(r), rf_volume_cdata(big), 9 * 9 * 9 * 4);
  assert_int_equal(dir_entries(), 1);
  rf_volume_close(&r);
  rf_volume_close(&big);
  rf_volume_close(&v);
  remove(rft_path("x.nrrd"));
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_dtypes),
      cmocka_unit_test(test_info_check),
      cmocka_unit_test(test_create_and_access),
      cmocka_unit_test(test_minmax_float_nan),
      cmocka_unit_test(test_hints_default),
      cmocka_unit_test(test_write_read_roundtrip),
      cmocka_unit_test(test_write_header),
      cmocka_unit_test(test_write_failures),
  };
  return cmocka_run_group_tests(tests, rft_setup, rft_teardown);
}
