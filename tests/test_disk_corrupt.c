/* Bad stores: every single flipped byte of a small store (three flip
 * patterns at every offset) is caught, at open or when its cell is read, with
 * a line naming the cell and the offset, and no other cell changes; every
 * truncation fails to open; missing, empty, wrong-magic, future-version,
 * over-promising and over-long files each give their own status; a header
 * whose fields are consistent nonsense never crashes; I/O faults injected
 * through the rf_store_io seam surface as RF_EIO.
 */
#include <errno.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <cmocka.h>
#include <zstd.h>

#include "disk/rf_disk.h"
#include "store_test_util.h"

static char good[600], bad[600];
static uint8_t *orig;
static size_t orig_n;
static rf_volume *vol;

static int is_open_failure(rf_status s) {
  return s == RF_ECORRUPT || s == RF_EFORMAT || s == RF_ETRUNC || s == RF_EVERSION;
}

/* The cell whose frame holds byte off, -1 if off is in header or index. */
static int64_t cell_at(const rf_store *d, size_t off) {
  for (int64_t c = 0; c < rf_store_grid(d)->cells_total; c++) {
    const rf__store_entry *e = rf__store_entry_at(d, c);
    if (off >= e->offset && off < e->offset + e->csize) return c;
  }
  return -1;
}

/* Every cell of the store at path: all but `broken` read back exactly. */
static void check_flip_caught(const rf_store *ref, size_t off) {
  char err[512], want[64];
  rf_store *d = NULL;
  rf_status s = rf_store_open(&d, bad, NULL, err, sizeof err);
  int64_t broken = cell_at(ref, off);
  if (s != RF_OK) {
    if (!is_open_failure(s) || !strstr(err, "offset"))
      fail_msg("flip at %zu: open gave %s: %s", off, rf_status_name(s), err);
    assert_int_equal(broken, -1);
    return;
  }
  assert_true(broken >= 0); /* header and index flips never open */
  const rf_grid *g = rf_store_grid(d);
  float *a = malloc(g->cell_values * sizeof(float)), *b = malloc(g->cell_values * sizeof(float));
  for (int64_t c = 0; c < g->cells_total; c++) {
    s = rf_store_read_cell(d, c, a, err, sizeof err);
    if (c != broken) {
      assert_int_equal(s, RF_OK);
      assert_int_equal(rf_cell_extract(g, RF_DTYPE_UINT16, rf_volume_cdata(vol), 0, g->dims[2],
                                       c, b), RF_OK);
      assert_memory_equal(a, b, g->cell_values * sizeof(float));
      continue;
    }
    if (s != RF_ECORRUPT) fail_msg("flip at %zu: cell %lld read gave %s", off, (long long)c, rf_status_name(s));
    snprintf(want, sizeof want, "cell %lld (offset %llu", (long long)c,
             (unsigned long long)rf__store_entry_at(ref, c)->offset);
    if (!strstr(err, want)) fail_msg("flip at %zu: message '%s' lacks '%s'", off, err, want);
  }
  int64_t nbad = 0;
  assert_int_equal(rf_store_verify(d, NULL, NULL, &nbad, err, sizeof err), RF_ECORRUPT);
  assert_int_equal(nbad, 1);
  free(a);
  free(b);
  rf_store_close(&d);
}

static void every_flipped_byte_is_caught(void **state) {
  (void)state;
  const uint8_t masks[] = {0x01, 0x80, 0xff};
  rf_store *ref = NULL;
  uint8_t *buf = malloc(orig_n);
  assert_int_equal(rf_store_open(&ref, good, NULL, NULL, 0), RF_OK);
  for (size_t m = 0; m < 3; m++)
    for (size_t off = 0; off < orig_n; off++) {
      memcpy(buf, orig, orig_n);
      buf[off] ^= masks[m];
      assert_int_equal(rft_write_file(bad, buf, orig_n), 0);
      check_flip_caught(ref, off);
    }
  rf_store_close(&ref);
  free(buf);
}

static void every_truncation_fails(void **state) {
  (void)state;
  char err[512];
  for (size_t n = 0; n < orig_n; n++) {
    rf_store *d = NULL;
    assert_int_equal(rft_write_file(bad, orig, n), 0);
    rf_status s = rf_store_open(&d, bad, NULL, err, sizeof err);
    if (s != RF_ETRUNC) fail_msg("truncated to %zu: %s: %s", n, rf_status_name(s), err);
    assert_null(d);
  }
}

/* Rewrite the header of the good store with f applied and a valid CRC. */
static void write_with_header(void (*f)(rf__store_header *h), size_t extra) {
  rf__store_header h;
  uint8_t *buf = calloc(1, orig_n + extra);
  memcpy(buf, orig, orig_n);
  rf__store_header_decode(buf, &h);
  f(&h);
  rf__store_header_encode(&h, buf);
  assert_int_equal(rft_write_file(bad, buf, orig_n + extra), 0);
  free(buf);
}

static void future_version(rf__store_header *h) { h->version = RF_STORE_FORMAT_VERSION + 1; }
static void promise_more(rf__store_header *h) { h->file_size += 100; }
static void identity(rf__store_header *h) { (void)h; }
static void bigger_dims(rf__store_header *h) { h->dims[0] = 1000000; }
static void other_ghost(rf__store_header *h) { h->ghost = 1; }

static rf_status open_bad(char *err, size_t n) {
  rf_store *d = NULL;
  rf_status s = rf_store_open(&d, bad, NULL, err, n);
  rf_store_close(&d);
  return s;
}

static void bad_files_each_say_why(void **state) {
  (void)state;
  char err[512], missing[640];
  snprintf(missing, sizeof missing, "%s/missing.rfb", rft_dir);
  rf_store *d = NULL;
  assert_int_equal(rf_store_open(&d, missing, NULL, err, sizeof err), RF_ENOENT);
  assert_non_null(strstr(err, "missing.rfb"));
  assert_int_equal(rft_write_file(bad, "", 0), 0);
  assert_int_equal(open_bad(err, sizeof err), RF_ETRUNC);
  assert_non_null(strstr(err, "empty"));
  assert_int_equal(rft_write_file(bad, "P5\n# not a store at all, just some text\n", 40), 0);
  assert_int_equal(open_bad(err, sizeof err), RF_EFORMAT);
  assert_non_null(strstr(err, "magic"));
  write_with_header(future_version, 0);
  assert_int_equal(open_bad(err, sizeof err), RF_EVERSION);
  assert_non_null(strstr(err, "format version 3 at offset 8; this build reads versions 1 to 2"));
  write_with_header(promise_more, 0);
  assert_int_equal(open_bad(err, sizeof err), RF_ETRUNC);
  assert_non_null(strstr(err, "promises"));
  write_with_header(identity, 7); /* trailing bytes */
  assert_int_equal(open_bad(err, sizeof err), RF_EFORMAT);
  write_with_header(bigger_dims, 0);
  assert_int_equal(open_bad(err, sizeof err), RF_EFORMAT);
  write_with_header(other_ghost, 0);
  assert_int_equal(open_bad(err, sizeof err), RF_EFORMAT);
  assert_int_equal(rf_store_open(&d, rft_dir, NULL, err, sizeof err), RF_EFORMAT);
}

/* An index whose CRC is recomputed after changing a cell's recorded range
 * (a writer bug, not a flip): the read still refuses the cell. */
static void index_range_is_checked_against_data(void **state) {
  (void)state;
  char err[512];
  uint8_t *buf = malloc(orig_n);
  rf__store_entry e;
  memcpy(buf, orig, orig_n);
  uint8_t *ix = buf + RF__STORE_HEADER_SIZE;
  rf__store_entry_decode(ix + 5 * RF__STORE_ENTRY_SIZE, &e);
  e.hi += 1;
  rf__store_entry_encode(&e, ix + 5 * RF__STORE_ENTRY_SIZE);
  size_t ixn = (size_t)rf__store_index_bytes(12) - 4;
  uint32_t crc = rf__store_crc(ix, ixn);
  for (int i = 0; i < 4; i++) ix[ixn + (size_t)i] = (uint8_t)(crc >> (8 * i));
  assert_int_equal(rft_write_file(bad, buf, orig_n), 0);
  rf_store *d = NULL;
  assert_int_equal(rf_store_open(&d, bad, NULL, NULL, 0), RF_OK);
  float *cell = malloc(rf_store_grid(d)->cell_values * sizeof(float));
  assert_int_equal(rf_store_read_cell(d, 5, cell, err, sizeof err), RF_ECORRUPT);
  assert_non_null(strstr(err, "cell 5 (offset"));
  assert_non_null(strstr(err, "differ"));
  free(cell);
  free(buf);
  rf_store_close(&d);
}

/* Random header fields with a valid CRC: a clean failure or a clean open. */
static void consistent_nonsense_headers(void **state) {
  (void)state;
  uint64_t seed = 42;
  uint8_t *buf = malloc(orig_n);
  for (int it = 0; it < 3000; it++) {
    memcpy(buf, orig, orig_n);
    int field = (int)(rf__splitmix64(&seed) % 30);
    uint64_t v = rf__splitmix64(&seed);
    int at = 8 + 4 * field; /* somewhere in 8..124 */
    int bits = (int)(v % 4);
    uint32_t val = bits == 0 ? (uint32_t)v : bits == 1 ? (uint32_t)(v % 5) : bits == 2 ? 0xffffffffu : (uint32_t)(v % 2048);
    for (int i = 0; i < 4; i++) buf[at + i] = (uint8_t)(val >> (8 * i));
    uint32_t crc = rf__store_crc(buf, RF__STORE_HEADER_CRC_AT);
    for (int i = 0; i < 4; i++) buf[RF__STORE_HEADER_CRC_AT + i] = (uint8_t)(crc >> (8 * i));
    assert_int_equal(rft_write_file(bad, buf, orig_n), 0);
    char err[512];
    rf_store *d = NULL;
    rf_status s = rf_store_open(&d, bad, NULL, err, sizeof err);
    if (s == RF_OK) {
      int64_t nbad;
      (void)rf_store_verify(d, NULL, NULL, &nbad, NULL, 0);
      rf_store_close(&d);
    } else {
      assert_true(is_open_failure(s));
    }
  }
  free(buf);
}

/* ---- the seam ---- */
static int fault_after, fault_errno;
static ssize_t faulty_pread(int fd, void *b, size_t n, off_t off) {
  if (fault_after-- == 0) {
    errno = fault_errno;
    return -1;
  }
  return pread(fd, b, n, off);
}
static ssize_t trickle_pread(int fd, void *b, size_t n, off_t off) {
  return pread(fd, b, n > 3 ? 3 : n, off);
}
static int eintr_left;
static ssize_t eintr_pread(int fd, void *b, size_t n, off_t off) {
  if (eintr_left-- > 0) {
    errno = EINTR;
    return -1;
  }
  return pread(fd, b, n, off);
}

static void io_faults_surface(void **state) {
  (void)state;
  char err[512];
  rf_store_io io = {0};
  rf_store_open_settings os;
  rf_store *d = NULL;
  rf_store_open_settings_default(&os);
  os.io = &io;
  io.pread = faulty_pread;
  fault_errno = EIO;
  fault_after = 0; /* the header read */
  assert_int_equal(rf_store_open(&d, good, &os, err, sizeof err), RF_EIO);
  assert_non_null(strstr(err, "header"));
  fault_after = 1; /* the index read */
  assert_int_equal(rf_store_open(&d, good, &os, err, sizeof err), RF_EIO);
  assert_non_null(strstr(err, "index"));
  fault_after = 2; /* the first cell */
  assert_int_equal(rf_store_open(&d, good, &os, err, sizeof err), RF_OK);
  float *cell = malloc(rf_store_grid(d)->cell_values * sizeof(float));
  assert_int_equal(rf_store_read_cell(d, 3, cell, err, sizeof err), RF_EIO);
  assert_non_null(strstr(err, "cell 3 (offset"));
  assert_int_equal(rf_store_read_cell(d, 3, cell, err, sizeof err), RF_OK);
  rf_store_close(&d);
  /* Short reads and EINTR are retried, never mistaken for the end. */
  io.pread = trickle_pread;
  assert_int_equal(rf_store_open(&d, good, &os, err, sizeof err), RF_OK);
  int64_t nbad = -1;
  assert_int_equal(rf_store_verify(d, NULL, NULL, &nbad, err, sizeof err), RF_OK);
  assert_int_equal(nbad, 0);
  rf_store_close(&d);
  io.pread = eintr_pread;
  eintr_left = 5;
  assert_int_equal(rf_store_open(&d, good, &os, err, sizeof err), RF_OK);
  assert_int_equal(rf_store_read_cell(d, 0, cell, err, sizeof err), RF_OK);
  rf_store_close(&d);
  free(cell);
}

/* A store whose frames are all sound but one cell's ghost voxel disagrees
 * with the neighbour that owns the voxel: the frame is re-encoded with valid
 * checksums (frame, index, header) and the frames after it moved, so only
 * the ghost check can find it. rf-brick verify names the cell. */
static void ghosts_that_disagree_fail_verify(void **state) {
  (void)state;
  char err[512], want[1024];
  rf_store *d = NULL;
  int64_t nbad = -1;
  assert_int_equal(rf_store_open(&d, good, NULL, err, sizeof err), RF_OK);
  assert_int_equal(rf_store_verify(d, NULL, NULL, &nbad, err, sizeof err), RF_OK);
  assert_int_equal(nbad, 0);
  const rf_grid *g = rf_store_grid(d);
  const size_t D = (size_t)g->cell_dim, cv = g->cell_values;
  const int64_t k = 4; /* cell (1, 1, 0); its x-ghosts at box x = 0, 1 lie in cell 3 */
  float *cell = malloc(cv * sizeof(float));
  assert_int_equal(rf_store_read_cell(d, k, cell, err, sizeof err), RF_OK);
  size_t at = 1 + D * (3 + D * 4); /* box (1, 3, 4): volume voxel (3, 5, 2) */
  float was = cell[at];
  cell[at] = was + 1.0f;
  rf_store_close(&d);
  rft_store_with_cell(good, bad, k, cell); /* re-encoded, every checksum whole */

  /* Every frame reads; only verify sees the disagreement. */
  assert_int_equal(rf_store_open(&d, bad, NULL, err, sizeof err), RF_OK);
  for (int64_t c = 0; c < 12; c++)
    assert_int_equal(rf_store_read_cell(d, c, cell, err, sizeof err), RF_OK);
  assert_int_equal(rf_store_verify(d, NULL, NULL, &nbad, err, sizeof err), RF_ECORRUPT);
  assert_int_equal(nbad, 1);
  snprintf(want, sizeof want, "%s: cell 4: ghost voxel (3, 5, 2) is %.9g, but cell 3 holds %.9g there",
           bad, was + 1.0f, was);
  assert_string_equal(err, want);
  rf_store_close(&d);

  rft_outcome r;
  char args[1024], line[2048];
  snprintf(args, sizeof args, "verify %s", bad);
  rft_exec(rft_tool("rf-brick"), args, rft_dir, &r);
  assert_int_equal(r.rc, 1);
  snprintf(line, sizeof line, "rf-brick: %s [RF_ECORRUPT]\nrf-brick: %s: 1 of 12 cells are bad\n",
           want, bad);
  assert_string_equal(r.err, line);
  free(cell);
}

static int setup(void **state) {
  (void)state;
  if (rft_scratch_open("corrupt") != 0) return -1;
  snprintf(good, sizeof good, "%s/good.rfb", rft_dir);
  snprintf(bad, sizeof bad, "%s/bad.rfb", rft_dir);
  vol = rft_volume(9, 7, 6, RF_DTYPE_UINT16, 1); /* 3 x 2 x 2 cells of 4 */
  if (rft_store(good, vol, 4, 2) != RF_OK) return -1;
  orig = rft_read_file(good, &orig_n);
  return orig ? 0 : -1;
}

static int teardown(void **state) {
  (void)state;
  free(orig);
  rf_volume_close(&vol);
  rft_scratch_close();
  return 0;
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(every_flipped_byte_is_caught),
      cmocka_unit_test(every_truncation_fails),
      cmocka_unit_test(bad_files_each_say_why),
      cmocka_unit_test(index_range_is_checked_against_data),
      cmocka_unit_test(consistent_nonsense_headers),
      cmocka_unit_test(io_faults_surface),
      cmocka_unit_test(ghosts_that_disagree_fail_verify),
  };
  return cmocka_run_group_tests(tests, setup, teardown);
}
