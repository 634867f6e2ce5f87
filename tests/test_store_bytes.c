/* The store writer's bytes: stores of known volumes (every dtype, one level
 * and a pyramid, format versions 1 and 2, a generated data set, several
 * thread counts) hash to the values captured from the writer that held the
 * whole index in memory and wrote it at the end; the streaming writer
 * writes each layer's entries as it goes and combines the index's CRC from
 * the layers', and must give the same files. A failed write of a layer's
 * entries is one line naming the offset, and leaves nothing behind. And
 * verify, which keeps a layer of cells in the store's own type, still
 * finds a ghost that differs from its owner by one unit (every integer
 * type) or only in its bits (float32 -0 against 0), with the line it gave
 * when it kept floats.
 */
#include <errno.h>
#include <zstd.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <cmocka.h>

#define RFT_TAG "storebytes"

#include "store_test_util.h"

/* FNV-1a, 64 bits, over the file's bytes. */
static uint64_t file_hash(const char *path, size_t *n) {
  uint8_t *b = rft_read_file(path, n);
  assert_non_null(b);
  uint64_t h = 0xcbf29ce484222325ull;
  for (size_t i = 0; i < *n; i++) h = (h ^ b[i]) * 0x100000001b3ull;
  free(b);
  return h;
}

typedef struct bytes_case {
  int nx, ny, nz;
  rf_dtype dt;
  int cell, levels, version, threads;
  int dataset;       /* 0: rft_volume; else an rf_dataset, through rf_store_write_dataset */
  size_t size;       /* the file's bytes */
  uint64_t hash;
} bytes_case;

static const bytes_case cases[] = {
    {37, 29, 41, RF_DTYPE_UINT16, 4, RF_STORE_LEVELS_AUTO, 0, 2, 0, 394756, 0x7554e34c8e69ca4cull},
    {37, 29, 41, RF_DTYPE_UINT16, 4, RF_STORE_LEVELS_AUTO, 0, 1, 0, 394756, 0x7554e34c8e69ca4cull},
    {33, 20, 26, RF_DTYPE_FLOAT32, 8, 1, 1, 3, 0, 155212, 0x574296956c304b4full},
    {30, 31, 17, RF_DTYPE_INT16, 5, 3, 0, 2, 0, 97882, 0xdaa115f337e3c950ull},
    {64, 64, 64, RF_DTYPE_UINT8, 16, RF_STORE_LEVELS_AUTO, 0, 2, 0, 198614, 0x9474da02ea0d8a61ull},
    {48, 40, 56, RF_DTYPE_UINT8, 8, 3, 0, 3, RF_DATASET_HEAD, 101502, 0x0da49221748fd289ull},
};

static rf_status write_case(const bytes_case *c, const char *path, char *err) {
  rf_store_writer_settings s;
  rf_store_writer_settings_default(&s);
  s.cell = c->cell;
  s.levels = c->levels;
  s.format_version = c->version;
  s.threads = c->threads;
  if (c->dataset) {
    int64_t dims[3] = {c->nx, c->ny, c->nz};
    return rf_store_write_dataset(path, (rf_dataset)c->dataset, dims, &s, err, 512);
  }
  rf_volume *v = rft_volume(c->nx, c->ny, c->nz, c->dt, 1);
  assert_non_null(v);
  rf_status st = rf_store_write_volume(path, v, &s, err, 512);
  rf_volume_close(&v);
  return st;
}

static void stores_are_byte_identical_to_the_captured_ones(void **state) {
  (void)state;
  int bad = 0;
  for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
    const bytes_case *c = &cases[i];
    char err[512] = "";
    const char *path = rft_path("case.rfb");
    rf_status st = write_case(c, path, err);
    if (st != RF_OK) fail_msg("case %zu: %s", i, err);
    size_t n;
    uint64_t h = file_hash(path, &n);
    if (n != c->size || h != c->hash) {
      print_error("case %zu: %zu bytes, hash 0x%016llxull; captured %zu bytes, 0x%016llxull\n", i, n,
                  (unsigned long long)h, c->size, (unsigned long long)c->hash);
      bad++;
    }
    /* and the store opens: the index's CRC (combined) holds */
    rf_store *d = NULL;
    assert_int_equal(rf_store_open(&d, path, NULL, err, sizeof err), RF_OK);
    rf_store_close(&d);
    unlink(path);
  }
  assert_int_equal(bad, 0);
}

/* ---- a failed write of a layer's entries ---- */
static int fail_write_at = -1;
static ssize_t failing_pwrite(int fd, const void *b, size_t n, off_t off) {
  if (fail_write_at-- == 0) {
    errno = ENOSPC;
    return -1;
  }
  return pwrite(fd, b, n, off);
}

static void a_failed_index_write_is_one_line(void **state) {
  (void)state;
  /* 12 x 10 x 14, cell 4: 3 x 3 cells a layer, one level; the writes are
   * layer 0's 9 frames, then its entries (the 10th write), at offset 128. */
  rf_store_io io = {.pwrite = failing_pwrite};
  rf_store_writer_settings s;
  char err[512] = "", want[1400];
  rf_volume *v = rft_volume(12, 10, 14, RF_DTYPE_UINT8, 1);
  rf_store_writer_settings_default(&s);
  s.cell = 4;
  s.threads = 1;
  s.io = &io;
  const char *path = rft_path("fail.rfb");
  fail_write_at = 9;
  assert_int_equal(rf_store_write_volume(path, v, &s, err, sizeof err), RF_EWRITE);
  fail_write_at = -1;
  const char *tmp = strstr(err, " to ");
  assert_non_null(tmp);
  const char *end = strstr(tmp, " at offset");
  assert_non_null(end);
  snprintf(want, sizeof want, "%s: cannot write the index of a cell layer%.*s at offset 128: %s", path,
           (int)(end - tmp), tmp, strerror(ENOSPC));
  assert_string_equal(err, want);
  assert_null(strchr(err, '\n'));
  assert_int_equal(rft_count_files(rft_dir), 0);
  rf_volume_close(&v);
}

/* A copy of src with cell 0's first box voxel (a clamped copy of volume
 * voxel (0, 0, 0), which cell 0 owns) set to the float to, its frame
 * re-encoded and every checksum made whole, so only the ghost check can
 * tell. */
static void write_with_ghost(const char *src, const char *dst, float to, float *was) {
  char err[512];
  rf_store *d = NULL;
  assert_int_equal(rf_store_open(&d, src, NULL, err, sizeof err), RF_OK);
  const size_t cv = rf_store_grid(d)->cell_values;
  float *cell = malloc(cv * sizeof(float));
  assert_int_equal(rf_store_read_cell(d, 0, cell, err, sizeof err), RF_OK);
  rf_store_close(&d);
  *was = cell[0];
  cell[0] = to;
  rft_store_with_cell(src, dst, 0, cell);
  free(cell);
}

static void verify_finds_a_ghost_off_by_one_unit_or_one_bit(void **state) {
  (void)state;
  const rf_dtype types[] = {RF_DTYPE_UINT8, RF_DTYPE_UINT16, RF_DTYPE_INT16, RF_DTYPE_FLOAT32};
  for (int i = 0; i < 4; i++) {
    char err[512], want[1400];
    rf_volume *v = rft_volume(12, 8, 8, types[i], 1);
    const char *good = rft_path("good.rfb"), *bad = rft_path("ghost.rfb");
    assert_int_equal(rft_store(good, v, 4, 2), RF_OK);
    rf_volume_close(&v);
    rf_store *d = NULL;
    int64_t nbad = -1;
    assert_int_equal(rf_store_open(&d, good, NULL, err, sizeof err), RF_OK);
    assert_int_equal(rf_store_verify(d, NULL, NULL, &nbad, err, sizeof err), RF_OK);
    assert_int_equal(nbad, 0);
    rf_store_close(&d);
    float was;
    /* volume voxel (0, 0, 0) is outside the ball: 0 (int16: -3000) */
    write_with_ghost(good, bad, types[i] == RF_DTYPE_FLOAT32 ? -0.0f
                                : types[i] == RF_DTYPE_INT16 ? -2999.0f : 1.0f, &was);
    assert_true(was == (types[i] == RF_DTYPE_INT16 ? -3000.0f : 0.0f));
    assert_int_equal(rf_store_open(&d, bad, NULL, err, sizeof err), RF_OK);
    assert_int_equal(rf_store_verify(d, NULL, NULL, &nbad, err, sizeof err), RF_ECORRUPT);
    assert_int_equal(nbad, 1);
    snprintf(want, sizeof want, "%s: cell 0: ghost voxel (0, 0, 0) is %s, but the cell itself holds %s there",
             bad, types[i] == RF_DTYPE_FLOAT32 ? "-0" : types[i] == RF_DTYPE_INT16 ? "-2999" : "1",
             types[i] == RF_DTYPE_INT16 ? "-3000" : "0");
    assert_string_equal(err, want);
    rf_store_close(&d);
    unlink(good), unlink(bad);
  }
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(stores_are_byte_identical_to_the_captured_ones),
      cmocka_unit_test(a_failed_index_write_is_one_line),
      cmocka_unit_test(verify_finds_a_ghost_off_by_one_unit_or_one_bit),
  };
  return cmocka_run_group_tests(tests, rft_setup, rft_teardown);
}
