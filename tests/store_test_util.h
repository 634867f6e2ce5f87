/* A store rewritten around one cell, for the tests of what only the ghost
 * check can find (test_disk_corrupt.c, test_store_bytes.c). */
#ifndef RAYFRONT_STORE_TEST_UTIL_H
#define RAYFRONT_STORE_TEST_UTIL_H

#include <zstd.h>

#include "rf_test_util.h"
#include "store/store_internal.h"

/* Write to dst a copy of the store at src in which cell k holds cell[]
 * (cell_values floats, converted to the store's type): its frame
 * re-encoded, the frames after it moved, its min/max and every checksum
 * (frame, index, header) made whole, so every frame still reads. */
static inline void rft_store_with_cell(const char *src, const char *dst, int64_t k,
                                       const float *cell) {
  char err[512];
  rf_store *d = NULL;
  assert_int_equal(rf_store_open(&d, src, NULL, err, sizeof err), RF_OK);
  const rf_grid *g = rf_store_grid(d);
  const rf_dtype t = rf__store_dtype(d);
  const size_t cv = g->cell_values;
  const int64_t n = g->cells_total;
  float lo, hi;
  rf_values_minmax(cell, cv, &lo, &hi);
  size_t raw_n = cv * rf_dtype_size(t), cap = ZSTD_compressBound(raw_n), on;
  uint8_t *raw = malloc(raw_n), *frame = malloc(cap), *orig = rft_read_file(src, &on);
  assert_non_null(raw);
  assert_non_null(frame);
  assert_non_null(orig);
  rf__store_to_native(t, cell, cv, raw);
  size_t fn = ZSTD_compress(frame, cap, raw, raw_n, 3);
  assert_false(ZSTD_isError(fn));
  const size_t ix0 = RF__STORE_HEADER_SIZE, ixn = (size_t)rf__store_index_bytes((uint64_t)n);
  size_t out_n = on - (size_t)rf__store_entry_at(d, k)->csize + fn;
  uint8_t *out = malloc(out_n), *p = out + ix0 + ixn;
  assert_non_null(out);
  memcpy(out, orig, ix0 + ixn);
  for (int64_t c = 0; c < n; c++) {
    rf__store_entry e = *rf__store_entry_at(d, c);
    const uint8_t *from = orig + e.offset;
    size_t len = (size_t)e.csize;
    if (c == k) {
      from = frame, len = fn;
      e.csize = fn, e.crc = rf__store_crc(frame, fn), e.lo = lo, e.hi = hi;
    }
    e.offset = (uint64_t)(p - out);
    memcpy(p, from, len);
    p += len;
    rf__store_entry_encode(&e, out + ix0 + (size_t)c * RF__STORE_ENTRY_SIZE);
  }
  assert_int_equal((size_t)(p - out), out_n);
  uint32_t crc = rf__store_crc(out + ix0, ixn - 4);
  for (int i = 0; i < 4; i++) out[ix0 + ixn - 4 + (size_t)i] = (uint8_t)(crc >> (8 * i));
  rf__store_header h;
  rf__store_header_decode(out, &h);
  h.file_size = out_n;
  rf__store_header_encode(&h, out);
  crc = rf__store_crc(out, RF__STORE_HEADER_CRC_AT);
  for (int i = 0; i < 4; i++) out[RF__STORE_HEADER_CRC_AT + i] = (uint8_t)(crc >> (8 * i));
  assert_int_equal(rft_write_file(dst, out, out_n), 0);
  rf_store_close(&d);
  free(raw), free(frame), free(orig), free(out);
}

#endif
