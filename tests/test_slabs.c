/* Tests of rf_volume_slabs beyond the invariant every format test checks
 * (slabs_check.h): argument and state errors, a compressed file whose
 * header is fine but whose data stops, which must open and then fail in the
 * read that reaches the end (RF_ETRUNC), a bad gzip checksum surfacing from
 * the last read, and a volume much deeper than any slab read in uneven
 * steps, equal to rf_volume_read's. */
#include "formats_util.h"

/* A gzip NRRD of dims d (uint16 big-endian), whole or cut to `keep` bytes of
 * its compressed data (0: all). */
static void write_nrrd_gz(const char *path, const int64_t d[3], size_t keep, int flip_crc) {
  size_t n = (size_t)(d[0] * d[1] * d[2]);
  double *v = malloc(n * sizeof *v);
  assert_non_null(v);
  fu_values(RF__ST_U16, n, v);
  unsigned char *b = fu_encode(RF__ST_U16, v, n, 1);
  char h[256];
  snprintf(h, sizeof h,
           "NRRD0004\ntype: uint16\ndimension: 3\nsizes: %lld %lld %lld\nencoding: gzip\n"
           "endian: big\n\n",
           (long long)d[0], (long long)d[1], (long long)d[2]);
  const char *tmp = rft_path("tmp.gz");
  fu_write_gz(tmp, b, n * 2, NULL, 0);
  FILE *f = fopen(tmp, "rb");
  assert_non_null(f);
  unsigned char *z = malloc(n * 4 + 1024);
  size_t zn = fread(z, 1, n * 4 + 1024, f);
  fclose(f);
  if (flip_crc) z[zn - 5] ^= 1; /* the CRC-32 before the length */
  rft_write(path, h, strlen(h), z, keep ? keep : zn);
  free(z);
  free(b);
  free(v);
}

static void test_bad_arguments(void **state) {
  (void)state;
  const int64_t d[3] = {5, 4, 6};
  const char *p = rft_path("args.nrrd");
  write_nrrd_gz(p, d, 0, 0);
  rf_volume_slabs *s = (rf_volume_slabs *)(uintptr_t)1;
  char err[256];
  uint16_t buf[5 * 4 * 7];
  assert_int_equal(rf_volume_slabs_open(NULL, NULL, &s, err, sizeof err), RF_EINVAL);
  assert_null(s);
  assert_int_equal(rf_volume_slabs_open(p, NULL, NULL, err, sizeof err), RF_EINVAL);
  assert_int_equal(rf_volume_slabs_open(rft_path("none.nrrd"), NULL, &s, err, sizeof err),
                   RF_ENOENT);
  assert_null(s);
  assert_int_equal(rf_volume_slabs_open(p, NULL, &s, err, sizeof err), RF_OK);
  assert_int_equal(rf_volume_slabs_info(s)->dtype, RF_DTYPE_UINT16);
  assert_int_equal(rf_volume_slabs_read(s, 0, buf, err, sizeof err), RF_EINVAL);
  assert_int_equal(rf_volume_slabs_read(s, 7, buf, err, sizeof err), RF_EINVAL);
  assert_int_equal(rf_volume_slabs_read(s, 1, NULL, err, sizeof err), RF_EINVAL);
  assert_int_equal(rf_volume_slabs_read(NULL, 1, buf, err, sizeof err), RF_EINVAL);
  assert_int_equal(rf_volume_slabs_read(s, 4, buf, err, sizeof err), RF_OK);
  assert_int_equal(rf_volume_slabs_next_z(s), 4);
  assert_int_equal(rf_volume_slabs_read(s, 3, buf, err, sizeof err), RF_EINVAL);
  assert_int_equal(rf_volume_slabs_read(s, 2, buf, err, sizeof err), RF_OK);
  assert_int_equal(rf_volume_slabs_read(s, 1, buf, err, sizeof err), RF_EINVAL);
  rf_volume_slabs_close(&s);
  assert_null(s);
  rf_volume_slabs_close(&s);
  rf_volume_slabs_close(NULL);
}

/* Opens (the header and the compressed size are plausible), then the read
 * that runs out of data fails, with a message naming the file. */
static void test_truncated_surfaces_in_read(void **state) {
  (void)state;
  const int64_t d[3] = {64, 64, 40};
  const char *p = rft_path("cut.nrrd");
  write_nrrd_gz(p, d, 30000, 0); /* about 3 of 40 incompressible planes */
  rf_volume_slabs *s = NULL;
  char err[256] = "";
  uint16_t *buf = malloc(64 * 64 * 2);
  assert_int_equal(rf_volume_slabs_open(p, NULL, &s, err, sizeof err), RF_OK);
  rf_status st = RF_OK;
  int64_t z = 0;
  for (; z < d[2] && st == RF_OK; z++) st = rf_volume_slabs_read(s, 1, buf, err, sizeof err);
  assert_int_equal(st, RF_ETRUNC);
  assert_true(z > 1); /* the first planes were in the part kept */
  assert_non_null(strstr(err, "cut.nrrd"));
  assert_non_null(strstr(err, "gzip data ends after"));
  assert_int_equal(rf_volume_slabs_read(s, 1, buf, err, sizeof err), RF_EINVAL);
  rf_volume_slabs_close(&s);
  free(buf);
  rft_read_fails(p, NULL, RF_ETRUNC, "gzip data ends after");
}

/* Every plane decodes; the last read checks the CRC and refuses it. */
static void test_checksum_in_last_read(void **state) {
  (void)state;
  const int64_t d[3] = {9, 8, 10};
  const char *p = rft_path("crc.nrrd");
  write_nrrd_gz(p, d, 0, 1);
  rf_volume_slabs *s = NULL;
  char err[256] = "";
  uint16_t buf[9 * 8 * 9];
  assert_int_equal(rf_volume_slabs_open(p, NULL, &s, err, sizeof err), RF_OK);
  assert_int_equal(rf_volume_slabs_read(s, 9, buf, err, sizeof err), RF_OK);
  assert_int_equal(rf_volume_slabs_read(s, 1, buf, err, sizeof err), RF_ECORRUPT);
  assert_non_null(strstr(err, "crc.nrrd"));
  rf_volume_slabs_close(&s);
}

/* A deep volume, raw and gzip NRRD, read in uneven steps. */
static void test_deep_uneven(void **state) {
  (void)state;
  const int64_t d[3] = {33, 17, 301};
  const char *p = rft_path("deep.nrrd");
  write_nrrd_gz(p, d, 0, 0);
  rf_volume *v = rft_read_ok(p, NULL); /* also slabs of 1, 3, 7 */
  rf_volume_slabs *s = NULL;
  char err[256] = "";
  size_t plane = 33 * 17 * 2;
  unsigned char *buf = malloc(plane * 64);
  assert_int_equal(rf_volume_slabs_open(p, NULL, &s, err, sizeof err), RF_OK);
  for (int64_t z = 0, k = 0; z < d[2]; k++) {
    int64_t nz = 1 + (k * 37) % 64;
    if (nz > d[2] - z) nz = d[2] - z;
    assert_int_equal(rf_volume_slabs_read(s, nz, buf, err, sizeof err), RF_OK);
    assert_memory_equal(buf, (const unsigned char *)rf_volume_cdata(v) + plane * (size_t)z,
                        plane * (size_t)nz);
    z += nz;
  }
  rf_volume_slabs_close(&s);
  free(buf);
  rf_volume_close(&v);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_bad_arguments),
      cmocka_unit_test(test_truncated_surfaces_in_read),
      cmocka_unit_test(test_checksum_in_last_read),
      cmocka_unit_test(test_deep_uneven),
  };
  return cmocka_run_group_tests(tests, rft_setup, rft_teardown);
}
