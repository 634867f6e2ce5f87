/* Reading one cell back: pread its frame, check the frame's CRC-32, zstd
 * decode it into the native cell, convert to floats, and check the values'
 * min/max against the index. This is the only path from a frame to floats,
 * shared by the provider's I/O threads, rf_store_read_cell and verify, so a
 * corrupt byte can never reach a render unnoticed. Buffers live in a
 * per-thread scratch so the provider allocates nothing per cell.
 */
#include <errno.h>
#include <stdlib.h>
#include <string.h>
#include <zstd.h>

#include "store/store_internal.h"

rf_status rf__store_scratch_init(const rf_store *d, rf__store_scratch *s) {
  rf_store_info info;
  rf_store_get_info(d, &info);
  memset(s, 0, sizeof *s);
  s->frame = rf__malloc(info.max_frame_bytes ? (size_t)info.max_frame_bytes : 1);
  s->raw = rf__malloc(rf__store_raw_bytes(d));
  s->dctx = ZSTD_createDCtx();
  if (!s->frame || !s->raw || !s->dctx) {
    rf__store_scratch_free(s);
    return RF_ENOMEM;
  }
  s->bytes = (size_t)info.max_frame_bytes + rf__store_raw_bytes(d) + ZSTD_sizeof_DCtx(s->dctx);
  return RF_OK;
}

void rf__store_scratch_free(rf__store_scratch *s) {
  free(s->frame);
  free(s->raw);
  ZSTD_freeDCtx(s->dctx);
  memset(s, 0, sizeof *s);
}

static rf_status fetch_frame(rf_store *d, rf__store_scratch *s, int64_t cell, uint64_t *calls,
                             uint64_t *bytes, char *errbuf, size_t errlen) {
  const rf__store_entry *e = rf__store_entry_at(d, cell);
  ssize_t r = rf__store_pread_full(rf__store_io(d), rf__store_fd(d), s->frame, (size_t)e->csize,
                                  e->offset, calls);
  if (r < 0)
    return rf__errf(errbuf, errlen, RF_EIO, "%s: cell %lld (offset %llu): read failed: %s",
                    rf_store_path(d), (long long)cell, (unsigned long long)e->offset,
                    strerror(errno));
  if (bytes) *bytes += (uint64_t)r;
  if ((uint64_t)r < e->csize)
    return rf__errf(errbuf, errlen, RF_ETRUNC,
                    "%s: cell %lld (offset %llu): file ends after %lld of %llu bytes",
                    rf_store_path(d), (long long)cell, (unsigned long long)e->offset,
                    (long long)r, (unsigned long long)e->csize);
  uint32_t crc = rf__store_crc(s->frame, (size_t)e->csize);
  if (crc != e->crc)
    return rf__errf(errbuf, errlen, RF_ECORRUPT,
                    "%s: cell %lld (offset %llu, %llu bytes): checksum mismatch (index %08x, "
                    "data %08x)", rf_store_path(d), (long long)cell,
                    (unsigned long long)e->offset, (unsigned long long)e->csize, e->crc, crc);
  return RF_OK;
}

static rf_status decode_frame(rf_store *d, rf__store_scratch *s, int64_t cell, float *dst,
                              char *errbuf, size_t errlen) {
  const rf__store_entry *e = rf__store_entry_at(d, cell);
  const rf_grid *g = rf_store_grid(d);
  size_t z = ZSTD_decompressDCtx(s->dctx, s->raw, (size_t)e->rsize, s->frame, (size_t)e->csize);
  float lo, hi;
  if (ZSTD_isError(z) || z != e->rsize)
    return rf__errf(errbuf, errlen, RF_ECORRUPT,
                    "%s: cell %lld (offset %llu): frame does not decode to one cell: %s",
                    rf_store_path(d), (long long)cell, (unsigned long long)e->offset,
                    ZSTD_isError(z) ? ZSTD_getErrorName(z) : "wrong size");
  rf__store_native_minmax(rf__store_dtype(d), s->raw, g->cell_values, &lo, &hi);
  rf__store_from_native(rf__store_dtype(d), s->raw, g->cell_values, dst);
  if (!rf__store_same_float(lo, e->lo) || !rf__store_same_float(hi, e->hi))
    return rf__errf(errbuf, errlen, RF_ECORRUPT,
                    "%s: cell %lld (offset %llu): values [%g, %g] differ from the index's "
                    "[%g, %g]", rf_store_path(d), (long long)cell,
                    (unsigned long long)e->offset, lo, hi, e->lo, e->hi);
  return RF_OK;
}

rf_status rf__store_load_cell(rf_store *d, rf__store_scratch *s, int64_t cell, float *dst,
                             uint64_t *calls, uint64_t *bytes, double *io_s,
                             double *decode_s, char *errbuf, size_t errlen) {
  double t0 = rf__now(), t1;
  rf_status st = fetch_frame(d, s, cell, calls, bytes, errbuf, errlen);
  t1 = rf__now();
  if (io_s) *io_s += t1 - t0;
  if (st != RF_OK) return st;
  st = decode_frame(d, s, cell, dst, errbuf, errlen);
  if (decode_s) *decode_s += rf__now() - t1;
  return st;
}

static rf_status check_cell_arg(const rf_store *d, int64_t cell, char *errbuf, size_t errlen) {
  if (!d) return rf__errf(errbuf, errlen, RF_EINVAL, "no store");
  if (cell < 0 || cell >= rf_store_grid(d)->cells_total)
    return rf__errf(errbuf, errlen, RF_ERANGE, "%s: no cell %lld", rf_store_path(d),
                    (long long)cell);
  return RF_OK;
}

rf_status rf_store_read_cell(rf_store *d, int64_t cell, float *dst, char *errbuf, size_t errlen) {
  rf__store_scratch s;
  rf_status st = check_cell_arg(d, cell, errbuf, errlen);
  if (st != RF_OK) return st;
  if (!dst) return rf__errf(errbuf, errlen, RF_EINVAL, "no destination");
  if ((st = rf__store_scratch_init(d, &s)) != RF_OK)
    return rf__errf(errbuf, errlen, st, "out of memory");
  st = rf__store_load_cell(d, &s, cell, dst, NULL, NULL, NULL, NULL, errbuf, errlen);
  rf__store_scratch_free(&s);
  return st;
}

rf_status rf_store_verify(rf_store *d, rf_store_verify_hook hook, void *user, int64_t *bad,
                         char *errbuf, size_t errlen) {
  rf__store_scratch s;
  float *cellbuf = NULL;
  int64_t nbad = 0;
  rf_status first = RF_OK, st;
  char line[512];
  if (bad) *bad = 0;
  if (!d) return rf__errf(errbuf, errlen, RF_EINVAL, "no store");
  cellbuf = rf__malloc(rf_store_grid(d)->cell_values * sizeof(float));
  if (!cellbuf || rf__store_scratch_init(d, &s) != RF_OK) {
    free(cellbuf);
    return rf__errf(errbuf, errlen, RF_ENOMEM, "out of memory");
  }
  for (int64_t c = 0; c < rf_store_grid(d)->cells_total; c++) {
    st = rf__store_load_cell(d, &s, c, cellbuf, NULL, NULL, NULL, NULL, line, sizeof line);
    if (st == RF_OK) continue;
    if (first == RF_OK) {
      first = st;
      rf__errf(errbuf, errlen, st, "%s", line);
    }
    nbad++;
    if (hook) hook(user, c, st, line);
  }
  rf__store_scratch_free(&s);
  free(cellbuf);
  if (bad) *bad = nbad;
  return first;
}
