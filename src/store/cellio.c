/* Reading one cell back: pread its frame, check the frame's CRC-32, zstd
 * decode it into the native cell (in place in the caller's buffer, or in the
 * scratch and converted to floats), and check the values' min/max against
 * the index. This is the only path from a frame to floats,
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

/* Decode into dst as floats, or (dst NULL) into ndst in the native type. */
static rf_status decode_frame(rf_store *d, rf__store_scratch *s, int64_t cell, float *dst,
                              void *ndst, char *errbuf, size_t errlen) {
  const rf__store_entry *e = rf__store_entry_at(d, cell);
  const rf_grid *g = rf_store_grid(d);
  void *raw = dst ? s->raw : ndst;
  size_t z = ZSTD_decompressDCtx(s->dctx, raw, (size_t)e->rsize, s->frame, (size_t)e->csize);
  float lo, hi;
  if (ZSTD_isError(z) || z != e->rsize)
    return rf__errf(errbuf, errlen, RF_ECORRUPT,
                    "%s: cell %lld (offset %llu): frame does not decode to one cell: %s",
                    rf_store_path(d), (long long)cell, (unsigned long long)e->offset,
                    ZSTD_isError(z) ? ZSTD_getErrorName(z) : "wrong size");
  rf__store_native_minmax(rf__store_dtype(d), raw, g->cell_values, &lo, &hi);
  if (dst) rf__store_from_native(rf__store_dtype(d), raw, g->cell_values, dst);
  if (!rf__store_same_float(lo, e->lo) || !rf__store_same_float(hi, e->hi))
    return rf__errf(errbuf, errlen, RF_ECORRUPT,
                    "%s: cell %lld (offset %llu): values [%g, %g] differ from the index's "
                    "[%g, %g]", rf_store_path(d), (long long)cell,
                    (unsigned long long)e->offset, lo, hi, e->lo, e->hi);
  return RF_OK;
}

static rf_status load_cell(rf_store *d, rf__store_scratch *s, int64_t cell, float *dst,
                           void *ndst, uint64_t *calls, uint64_t *bytes, double *io_s,
                           double *decode_s, char *errbuf, size_t errlen) {
  double t0 = rf__now(), t1;
  rf_status st = fetch_frame(d, s, cell, calls, bytes, errbuf, errlen);
  t1 = rf__now();
  if (io_s) *io_s += t1 - t0;
  if (st != RF_OK) return st;
  st = decode_frame(d, s, cell, dst, ndst, errbuf, errlen);
  if (decode_s) *decode_s += rf__now() - t1;
  return st;
}

rf_status rf__store_load_cell(rf_store *d, rf__store_scratch *s, int64_t cell, float *dst,
                             uint64_t *calls, uint64_t *bytes, double *io_s,
                             double *decode_s, char *errbuf, size_t errlen) {
  return load_cell(d, s, cell, dst, NULL, calls, bytes, io_s, decode_s, errbuf, errlen);
}

rf_status rf__store_load_cell_native(rf_store *d, rf__store_scratch *s, int64_t cell, void *dst,
                                    uint64_t *calls, uint64_t *bytes, double *io_s,
                                    double *decode_s, char *errbuf, size_t errlen) {
  return load_cell(d, s, cell, NULL, dst, calls, bytes, io_s, decode_s, errbuf, errlen);
}

static rf_status check_cell_arg(const rf_store *d, int64_t cell, char *errbuf, size_t errlen) {
  if (!d) return rf__errf(errbuf, errlen, RF_EINVAL, "no store");
  if (cell < 0 || cell >= rf_store_grid(d)->cells_total)
    return rf__errf(errbuf, errlen, RF_ERANGE, "%s: no cell %lld", rf_store_path(d),
                    (long long)cell);
  return RF_OK;
}

/* One cell read with the store's kept scratch (a zstd context and the
 * frame buffer: making them per read cost more than the read), or with one
 * made for this read if another thread holds that. */
static rf_status read_one(rf_store *d, int64_t cell, float *dst, void *ndst, char *errbuf,
                          size_t errlen) {
  rf_status st = check_cell_arg(d, cell, errbuf, errlen);
  if (st != RF_OK) return st;
  if (!dst && !ndst) return rf__errf(errbuf, errlen, RF_EINVAL, "no destination");
  rf__store_scratch own, *s = rf__store_take_scratch(d);
  if (!s && (st = rf__store_scratch_init(d, &own)) != RF_OK)
    return rf__errf(errbuf, errlen, st, "out of memory");
  st = load_cell(d, s ? s : &own, cell, dst, ndst, NULL, NULL, NULL, NULL, errbuf, errlen);
  if (s) rf__store_give_scratch(d);
  else rf__store_scratch_free(&own);
  return st;
}

rf_status rf_store_read_cell(rf_store *d, int64_t cell, float *dst, char *errbuf, size_t errlen) {
  return read_one(d, cell, dst, NULL, errbuf, errlen);
}

rf_status rf_store_read_cell_native(rf_store *d, int64_t cell, void *dst, char *errbuf,
                                    size_t errlen) {
  return read_one(d, cell, NULL, dst, errbuf, errlen);
}

/* ---- verify: every frame, then every ghost against its owner ------------- */

/* A stored voxel of a cell box is a ghost copy of the volume voxel it lies
 * over (clamped into the volume), and that voxel is interior to exactly one
 * cell, its owner. The copies must be bit-identical, or the disk and mpi
 * providers, which read cells from the store, would render differently from
 * shm, which cuts them from the volume. */
typedef struct verify_ctx {
  rf_store *d;
  const rf_grid *g;
  rf_dtype t;            /* the cells are kept in the store's own type */
  size_t vs;             /* its size */
  rf_store_verify_hook hook;
  void *user;
  uint8_t *bad;          /* per cell: already reported */
  int64_t nbad;
  rf_status first;
  char *errbuf;
  size_t errlen;
} verify_ctx;

static void verify_report(verify_ctx *v, int64_t cell, rf_status st, const char *line) {
  if (v->first == RF_OK) {
    v->first = st;
    rf__errf(v->errbuf, v->errlen, st, "%s", line);
  }
  if (!v->bad[cell]) v->nbad++;
  v->bad[cell] = 1;
  if (v->hook) v->hook(v->user, cell, st, line);
}

/* The voxels of box x (cell coordinates xc) that owner cell yc holds in its
 * interior, on one axis: x's box index, y's box index and the volume index,
 * n of them. */
static int owned_run(const rf_grid *g, int axis, int xc, int yc, int *xi, int *yi, int64_t *vi) {
  const int E = g->cell, G = g->ghost, D = E + 2 * G;
  int n = 0;
  for (int i = 0; i < D; i++) {
    int64_t p = (int64_t)xc * E - G + i;
    int64_t v = p < 0 ? 0 : p >= g->dims[axis] ? g->dims[axis] - 1 : p;
    if (v / E != yc) continue;
    xi[n] = i, yi[n] = (int)(v - (int64_t)yc * E + G), vi[n] = v;
    n++;
  }
  return n;
}

/* Voxel i of native cell a is bit for bit voxel j of native cell b. In the
 * store's own type that is the floats' bitwise equality too: every integer
 * type converts to float exactly and one-to-one, and float32 is its bits. */
static int same_native(size_t vs, const uint8_t *a, size_t i, const uint8_t *b, size_t j) {
  if (vs == 1) return a[i] == b[j];
  return memcmp(a + vs * i, b + vs * j, vs) == 0;
}

/* Box x's copies of the voxels owned by cell y against y's own (both
 * native cells); a mismatch reports x (the one whose ghost is wrong), once. */
static void ghosts_against(verify_ctx *v, int64_t x, const uint8_t *xd, int64_t y,
                           const uint8_t *yd) {
  const rf_grid *g = v->g;
  const size_t D = (size_t)(g->cell + 2 * g->ghost);
  int xc[3], yc[3], xi[3][1024 + 8], yi[3][1024 + 8], n[3];
  int64_t vi[3][1024 + 8];
  if (v->bad[x]) return;
  rf_grid_cell_coords(g, x, xc);
  rf_grid_cell_coords(g, y, yc);
  for (int a = 0; a < 3; a++)
    if ((n[a] = owned_run(g, a, xc[a], yc[a], xi[a], yi[a], vi[a])) == 0) return;
  for (int k = 0; k < n[2]; k++)
    for (int j = 0; j < n[1]; j++)
      for (int i = 0; i < n[0]; i++) {
        size_t ia = (size_t)xi[0][i] + D * ((size_t)xi[1][j] + D * (size_t)xi[2][k]);
        size_t ib = (size_t)yi[0][i] + D * ((size_t)yi[1][j] + D * (size_t)yi[2][k]);
        if (same_native(v->vs, xd, ia, yd, ib)) continue;
        float a, b;
        rf__store_from_native(v->t, xd + v->vs * ia, 1, &a);
        rf__store_from_native(v->t, yd + v->vs * ib, 1, &b);
        char line[512], who[64];
        if (x == y) snprintf(who, sizeof who, "the cell itself");
        else snprintf(who, sizeof who, "cell %lld", (long long)y);
        snprintf(line, sizeof line,
                 "%s: cell %lld: ghost voxel (%lld, %lld, %lld) is %.9g, but %s holds %.9g "
                 "there", rf_store_path(v->d), (long long)x, (long long)vi[0][i],
                 (long long)vi[1][j], (long long)vi[2][k], a, who, b);
        verify_report(v, x, RF_ECORRUPT, line);
        return;
      }
}

rf_status rf_store_verify(rf_store *d, rf_store_verify_hook hook, void *user, int64_t *bad,
                         char *errbuf, size_t errlen) {
  rf__store_scratch s;
  verify_ctx v = {d, NULL, RF_DTYPE_UINT8, 1, hook, user, NULL, 0, RF_OK, errbuf, errlen};
  uint8_t *win = NULL;
  uint8_t *ok = NULL;
  rf_status st;
  char line[512];
  if (bad) *bad = 0;
  if (!d) return rf__errf(errbuf, errlen, RF_EINVAL, "no store");
  const rf_grid *g = v.g = rf_store_grid(d);
  const int64_t nx = g->ncells[0], ny = g->ncells[1], total = g->cells_total;
  v.t = rf__store_dtype(d);
  v.vs = rf_dtype_size(v.t);
  /* Cells are checked in id order against their already-decoded lower
   * neighbours (the 13 of 26 with smaller ids), both ways, so a window of
   * the last nx*ny + nx + 2 decoded cells is enough: one layer of cells,
   * kept in the store's type (a quarter of floats for uint8). */
  int64_t w = nx * ny + nx + 2 < total ? nx * ny + nx + 2 : total;
  const size_t cb = rf__store_raw_bytes(d);
  size_t bytes;
  if (rf__mul_size((size_t)w, cb, &bytes) ||
      !(win = rf__malloc(bytes)) || !(ok = rf__calloc((size_t)w, 1)) ||
      !(v.bad = rf__calloc((size_t)total, 1)) || rf__store_scratch_init(d, &s) != RF_OK) {
    free(win), free(ok), free(v.bad);
    return rf__errf(errbuf, errlen, RF_ENOMEM, "out of memory");
  }
  for (int64_t c = 0; c < total; c++) {
    uint8_t *cur = win + (size_t)(c % w) * cb;
    st = rf__store_load_cell_native(d, &s, c, cur, NULL, NULL, NULL, NULL, line, sizeof line);
    ok[c % w] = st == RF_OK;
    if (st != RF_OK) {
      verify_report(&v, c, st, line);
      continue;
    }
    int cc[3];
    rf_grid_cell_coords(g, c, cc);
    for (int dz = -1; dz <= 0; dz++)
      for (int dy = -1; dy <= 1; dy++)
        for (int dx = -1; dx <= 1; dx++) {
          if (dz == 0 && (dy > 0 || (dy == 0 && dx > 0))) continue; /* not lower */
          int o[3] = {cc[0] + dx, cc[1] + dy, cc[2] + dz};
          if (o[0] < 0 || o[1] < 0 || o[2] < 0 || o[0] >= nx || o[1] >= ny) continue;
          int64_t oid = rf_grid_cell_id(g, o[0], o[1], o[2]);
          if (!ok[oid % w]) continue; /* its frame is bad: reported already */
          const uint8_t *od = win + (size_t)(oid % w) * cb;
          ghosts_against(&v, c, cur, oid, od);
          if (oid != c) ghosts_against(&v, oid, od, c, cur);
        }
  }
  rf__store_scratch_free(&s);
  free(win);
  free(ok);
  free(v.bad);
  if (bad) *bad = v.nbad;
  return v.first;
}

/* ---- verify_filter: a coarse level against the mean of the level above --- */

/* Floats to and from voxels in the host's own order (the filter's planes
 * are the writer's: host order, unlike the little-endian frames). */
static void floats_to_host(rf_dtype t, const float *src, size_t n, void *dst) {
  for (size_t i = 0; i < n; i++) switch (t) {
      case RF_DTYPE_UINT8: ((uint8_t *)dst)[i] = (uint8_t)src[i]; break;
      case RF_DTYPE_UINT16: ((uint16_t *)dst)[i] = (uint16_t)src[i]; break;
      case RF_DTYPE_INT16: ((int16_t *)dst)[i] = (int16_t)src[i]; break;
      case RF_DTYPE_FLOAT32: ((float *)dst)[i] = src[i]; break;
    }
}

static void host_to_floats(rf_dtype t, const void *src, size_t n, float *dst) {
  for (size_t i = 0; i < n; i++) switch (t) {
      case RF_DTYPE_UINT8: dst[i] = ((const uint8_t *)src)[i]; break;
      case RF_DTYPE_UINT16: dst[i] = ((const uint16_t *)src)[i]; break;
      case RF_DTYPE_INT16: dst[i] = ((const int16_t *)src)[i]; break;
      case RF_DTYPE_FLOAT32: dst[i] = ((const float *)src)[i]; break;
    }
}

/* Fine cell fc's interior voxels into the host-order block (bn voxels per
 * axis, its origin at fine voxel o). */
static void put_interior(const rf_grid *g, rf_dtype t, const float *cell, const int fc[3],
                         const int64_t o[3], const int64_t bn[3], uint8_t *block) {
  const int64_t E = g->cell, G = g->ghost, D = g->cell_dim;
  size_t vs = rf_dtype_size(t);
  for (int64_t k = 0; k < E; k++) {
    int64_t z = (int64_t)fc[2] * E + k - o[2];
    if (z < 0 || z >= bn[2]) continue;
    for (int64_t j = 0; j < E; j++) {
      int64_t y = (int64_t)fc[1] * E + j - o[1];
      if (y < 0 || y >= bn[1]) continue;
      int64_t x0 = (int64_t)fc[0] * E - o[0], n = E;
      if (x0 + n > bn[0]) n = bn[0] - x0;
      if (n <= 0) continue;
      const float *src = cell + (size_t)(G + D * ((j + G) + D * (k + G)));
      floats_to_host(t, src, (size_t)n, block + vs * (size_t)(x0 + bn[0] * (y + bn[1] * z)));
    }
  }
}

rf_status rf_store_verify_filter(rf_store *fine, rf_store *coarse, rf_store_verify_hook hook,
                                void *user, int64_t *bad, char *errbuf, size_t errlen) {
  if (bad) *bad = 0;
  if (!fine || !coarse) return rf__errf(errbuf, errlen, RF_EINVAL, "no store");
  const rf_grid *gf = rf_store_grid(fine), *gc = rf_store_grid(coarse);
  rf_dtype t = rf__store_dtype(fine);
  rf_store_info fi, ci;
  rf_store_get_info(fine, &fi);
  rf_store_get_info(coarse, &ci);
  int fits = t == rf__store_dtype(coarse) && gf->cell == gc->cell;
  for (int a = 0; a < 3; a++) fits &= gc->dims[a] == (gf->dims[a] + 1) / 2;
  if (!fits)
    return rf__errf(errbuf, errlen, RF_EINVAL, "%s: level %d is not one level below %s level %d",
                    rf_store_path(coarse), ci.level, rf_store_path(fine), fi.level);
  const int64_t E = gf->cell, G = gf->ghost, D = gf->cell_dim;
  const size_t vs = rf_dtype_size(t), cv = gf->cell_values;
  const size_t blk = (size_t)(2 * E) * (size_t)(2 * E) * (size_t)(2 * E) * vs;
  const size_t cplane = (size_t)E * (size_t)E * vs;
  uint8_t *block = rf__malloc(blk), *plane = rf__malloc(cplane);
  float *cell = rf__malloc(cv * sizeof(float)), *want = rf__malloc((size_t)E * (size_t)E * sizeof(float));
  float *got = rf__malloc(cv * sizeof(float));
  rf__store_scratch s;
  int scratch = 0;
  rf_status first = RF_OK, st;
  int64_t nbad = 0;
  char line[512];
  if (!block || !plane || !cell || !want || !got || rf__store_scratch_init(fine, &s) != RF_OK) {
    first = rf__errf(errbuf, errlen, RF_ENOMEM, "out of memory");
    goto done;
  }
  scratch = 1;
  for (int64_t c = 0; c < gc->cells_total; c++) {
    int cc[3];
    int64_t o[3], bn[3], cn[3];
    rf_grid_cell_coords(gc, c, cc);
    for (int a = 0; a < 3; a++) {
      o[a] = 2 * E * cc[a];
      bn[a] = gf->dims[a] - o[a] < 2 * E ? gf->dims[a] - o[a] : 2 * E;
      cn[a] = gc->dims[a] - E * cc[a] < E ? gc->dims[a] - E * cc[a] : E;
    }
    int ok = 1;
    /* The (up to) 8 fine cells under this coarse cell. */
    for (int dz = 0; dz < 2 && ok; dz++)
      for (int dy = 0; dy < 2 && ok; dy++)
        for (int dx = 0; dx < 2 && ok; dx++) {
          int fc[3] = {2 * cc[0] + dx, 2 * cc[1] + dy, 2 * cc[2] + dz};
          if (fc[0] >= gf->ncells[0] || fc[1] >= gf->ncells[1] || fc[2] >= gf->ncells[2]) continue;
          int64_t id = rf_grid_cell_id(gf, fc[0], fc[1], fc[2]);
          st = rf__store_load_cell(fine, &s, id, cell, NULL, NULL, NULL, NULL, line, sizeof line);
          if (st != RF_OK) {
            ok = 0;
            if (first == RF_OK) first = rf__errf(errbuf, errlen, st, "%s", line);
            nbad++;
            if (hook) hook(user, c, st, line);
            break;
          }
          put_interior(gf, t, cell, fc, o, bn, block);
        }
    if (!ok) continue;
    if ((st = rf_store_read_cell(coarse, c, got, line, sizeof line)) != RF_OK) {
      if (first == RF_OK) first = rf__errf(errbuf, errlen, st, "%s", line);
      nbad++;
      if (hook) hook(user, c, st, line);
      continue;
    }
    const size_t fplane = (size_t)bn[0] * (size_t)bn[1] * vs;
    for (int64_t k = 0; k < cn[2] && ok; k++) {
      const uint8_t *pa = block + fplane * (size_t)(2 * k);
      const uint8_t *pb = block + fplane * (size_t)(2 * k + 1 < bn[2] ? 2 * k + 1 : bn[2] - 1);
      rf__level_down(t, pa, pb, bn[0], bn[1], plane);
      host_to_floats(t, plane, (size_t)(cn[0] * cn[1]), want);
      for (int64_t j = 0; j < cn[1] && ok; j++)
        for (int64_t i = 0; i < cn[0] && ok; i++) {
          float w = want[i + cn[0] * j];
          float g = got[(size_t)((i + G) + D * ((j + G) + D * (k + G)))];
          if (rf__store_same_float(w, g)) continue;
          snprintf(line, sizeof line,
                   "%s: level %d cell %lld: voxel (%lld, %lld, %lld) is %.9g, but the mean of "
                   "level %d is %.9g", rf_store_path(coarse), ci.level, (long long)c,
                   (long long)(E * cc[0] + i), (long long)(E * cc[1] + j),
                   (long long)(E * cc[2] + k), g, fi.level, w);
          if (first == RF_OK) first = rf__errf(errbuf, errlen, RF_ECORRUPT, "%s", line);
          nbad++;
          if (hook) hook(user, c, RF_ECORRUPT, line);
          ok = 0;
        }
    }
  }
done:
  if (scratch) rf__store_scratch_free(&s);
  free(block), free(plane), free(cell), free(want), free(got);
  if (bad) *bad = nbad;
  return first;
}
