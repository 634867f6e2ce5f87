/* Opening and reading a store. Open checks everything but the frames: the
 * magic, the version, the header's and the index's CRC-32, every field, that
 * the file is exactly as long as the header says, and that the frames tile
 * the data region in cell order (so every byte lies under some checksum).
 * A cell read checks its frame's CRC, that it decodes to exactly one cell,
 * and that the values span the index's min/max. Every failure is one line
 * naming the file, the cell and the offset. The open store is immutable and
 * shared; only the first-error note is behind a mutex.
 */
#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>
#include <zstd.h>

#include "store/store_internal.h"

/* One level of the file. */
typedef struct slevel {
  rf_volume_info info;
  rf_grid grid;
  int64_t first;              /* its first entry in the file's index */
  rf_store_level_info sum;
} slevel;

struct rf_store {
  rf_store_io io;
  char *path;
  int fd;
  rf__store_header h;
  int levels, level;          /* in the file; the one opened */
  slevel lv[RF_STORE_MAX_LEVELS];
  rf_volume_info info;        /* the level opened */
  rf_grid grid;
  rf__store_entry *index;     /* the level opened: its cells, from 0 */
  uint64_t data_offset, file_size, max_frame;
  uint32_t header_crc, index_crc; /* as stored (and checked) */
  size_t rsize;
  rf_store_info summary;
  pthread_mutex_t lock;
  int lock_ok;
  /* The one-cell reads' scratch (rf__store_take_scratch): made at the first
   * read, kept until close; a read while another holds it makes its own. */
  pthread_mutex_t one_lock;
  int one_lock_ok, one_ready;
  rf__store_scratch one;
  char last_err[512];
  /* Other levels of the same file, opened once on demand and shared
   * (rf__store_sibling), closed with this one. */
  rf_store *sib[RF_STORE_MAX_LEVELS];
};

typedef struct err_ctx {
  char *buf;
  size_t len;
} err_ctx;

_Static_assert(sizeof(rf_store_open_settings) == sizeof(void *) + 32,
               "rf_store_open_settings keeps its size");
void rf_store_open_settings_default(rf_store_open_settings *s) { memset(s, 0, sizeof *s); }

static rf_status open_file(rf_store *d, err_ctx *e) {
  struct stat st;
  /* O_NONBLOCK: a FIFO must not block the open; it is refused below. The
   * flag means nothing to the regular file's preads. */
  d->fd = d->io.open(d->path, O_RDONLY | O_NONBLOCK | O_CLOEXEC, 0);
  if (d->fd < 0) {
    rf_status s = errno == ENOENT ? RF_ENOENT : RF_EIO;
    return rf__errf(e->buf, e->len, s, "%s: cannot open: %s", d->path, strerror(errno));
  }
  if (d->io.fstat(d->fd, &st) != 0)
    return rf__errf(e->buf, e->len, RF_EIO, "%s: cannot stat: %s", d->path, strerror(errno));
  if (!S_ISREG(st.st_mode))
    return rf__errf(e->buf, e->len, RF_EFORMAT, "%s: not a regular file (%s)", d->path,
                    rf__file_kind(st.st_mode));
  d->file_size = (uint64_t)st.st_size;
  if (d->file_size == 0)
    return rf__errf(e->buf, e->len, RF_ETRUNC, "%s: empty file, not a brick store", d->path);
  return RF_OK;
}

static rf_status read_at(rf_store *d, void *buf, size_t n, uint64_t off, const char *what,
                         err_ctx *e) {
  ssize_t r = rf__store_pread_full(&d->io, d->fd, buf, n, off, NULL);
  if (r < 0)
    return rf__errf(e->buf, e->len, RF_EIO, "%s: cannot read %s at offset %llu: %s", d->path,
                    what, (unsigned long long)off, strerror(errno));
  if ((size_t)r < n)
    return rf__errf(e->buf, e->len, RF_ETRUNC,
                    "%s: truncated: %s at offset %llu has %lld of %zu bytes", d->path, what,
                    (unsigned long long)off, (long long)r, n);
  return RF_OK;
}

static rf_status read_header(rf_store *d, err_ctx *e) {
  uint8_t b[RF__STORE_HEADER_SIZE] = {0};
  size_t n = d->file_size < sizeof b ? (size_t)d->file_size : sizeof b;
  rf_status s = read_at(d, b, n, 0, "the header", e);
  if (s != RF_OK) return s;
  if (n < RF__STORE_MAGIC_LEN && memcmp(b, RF__STORE_MAGIC, n) == 0)
    return rf__errf(e->buf, e->len, RF_ETRUNC, "%s: truncated: %zu bytes, within the magic",
                    d->path, n);
  if (n < RF__STORE_MAGIC_LEN || memcmp(b, RF__STORE_MAGIC, RF__STORE_MAGIC_LEN) != 0)
    return rf__errf(e->buf, e->len, RF_EFORMAT,
                    "%s: not a RayFront brick store (bad magic at offset 0)", d->path);
  rf__store_header_decode(b, &d->h);
  if (n >= 12 && (d->h.version < 1 || d->h.version > RF_STORE_FORMAT_VERSION))
    return rf__errf(e->buf, e->len, d->h.version > RF_STORE_FORMAT_VERSION ? RF_EVERSION : RF_EFORMAT,
                    "%s: format version %u at offset 8; this build reads versions 1 to %d",
                    d->path, d->h.version, RF_STORE_FORMAT_VERSION);
  if (n < sizeof b)
    return rf__errf(e->buf, e->len, RF_ETRUNC, "%s: truncated: header has %zu of %d bytes",
                    d->path, n, RF__STORE_HEADER_SIZE);
  uint32_t stored = (uint32_t)b[124] | (uint32_t)b[125] << 8 | (uint32_t)b[126] << 16 |
                    (uint32_t)b[127] << 24;
  uint32_t got = rf__store_crc(b, RF__STORE_HEADER_CRC_AT);
  d->header_crc = stored;
  if (stored != got)
    return rf__errf(e->buf, e->len, RF_ECORRUPT,
                    "%s: header (offset 0, %d bytes): checksum mismatch (stored %08x, computed "
                    "%08x)", d->path, RF__STORE_HEADER_SIZE, stored, got);
  return RF_OK;
}

static rf_status bad_field(rf_store *d, err_ctx *e, const char *field, unsigned long long v) {
  return rf__errf(e->buf, e->len, RF_EFORMAT, "%s: header field %s has unsupported value %llu",
                  d->path, field, v);
}

/* The header's fields, now known to be as written: do they make sense?
 * Then every level's geometry (derived from level 0's) and where its
 * entries start in the index. */
static rf_status check_header(rf_store *d, err_ctx *e) {
  const rf__store_header *h = &d->h;
  rf_status s;
  if (h->header_size != RF__STORE_HEADER_SIZE) return bad_field(d, e, "header_size", h->header_size);
  if (h->compression != RF__STORE_ZSTD) return bad_field(d, e, "compression", h->compression);
  if (h->ghost != RF_GHOST) return bad_field(d, e, "ghost", h->ghost);
  if (h->version == 1 && h->levels != 0) return bad_field(d, e, "flags", h->levels);
  if (h->version >= 2 && (h->levels < 1 || h->levels > RF_STORE_MAX_LEVELS))
    return bad_field(d, e, "levels", h->levels);
  d->levels = h->version == 1 ? 1 : (int)h->levels;
  if (h->index_offset != RF__STORE_HEADER_SIZE) return bad_field(d, e, "index_offset", h->index_offset);
  if (h->cell < 2 || h->cell > 1024) return bad_field(d, e, "cell", h->cell);
  rf_volume_info info0;
  info0.dtype = (rf_dtype)h->dtype;
  for (int a = 0; a < 3; a++) {
    info0.dims[a] = h->dims[a];
    info0.spacing[a] = h->spacing[a];
  }
  if ((s = rf_volume_info_check(&info0)) != RF_OK)
    return rf__errf(e->buf, e->len, RF_EFORMAT, "%s: header describes a bad volume: %s",
                    d->path, rf_strerror(s));
  if (d->levels > rf_levels_max(info0.dims))
    return bad_field(d, e, "levels", h->levels);
  int64_t total = 0;
  for (int l = 0; l < d->levels; l++) {
    slevel *L = &d->lv[l];
    if (l == 0) L->info = info0;
    else if (rf_level_info(&info0, l, &L->info) != RF_OK)
      return rf__errf(e->buf, e->len, RF_EFORMAT, "%s: header's level %d is unusable", d->path, l);
    if ((s = rf_grid_init(&L->grid, &L->info, (int)h->cell)) != RF_OK)
      return rf__errf(e->buf, e->len, RF_EFORMAT, "%s: header's cell grid%s is unusable: %s",
                      d->path, l ? " of a coarser level" : "", rf_strerror(s));
    L->first = total;
    total += L->grid.cells_total;
    for (int a = 0; a < 3; a++) {
      L->sum.dims[a] = L->info.dims[a];
      L->sum.spacing[a] = L->info.spacing[a];
      L->sum.ncells[a] = L->grid.ncells[a];
    }
    L->sum.cells = L->grid.cells_total;
  }
  for (int a = 0; a < 3; a++)
    if (h->ncells[a] != (uint32_t)d->lv[0].grid.ncells[a]) return bad_field(d, e, "ncells", h->ncells[a]);
  if (h->cells_total != (uint64_t)total || total > INT32_MAX)
    return bad_field(d, e, "cells_total", h->cells_total);
  if (rf__mul_size(d->lv[0].grid.cell_values, rf_dtype_size(info0.dtype), &d->rsize))
    return rf__errf(e->buf, e->len, RF_EOVERFLOW, "%s: cell size overflows", d->path);
  d->data_offset = RF__STORE_HEADER_SIZE + rf__store_index_bytes(h->cells_total);
  return RF_OK;
}

static rf_status check_size(rf_store *d, err_ctx *e) {
  unsigned long long want = d->h.file_size, have = d->file_size;
  if (want < d->data_offset)
    return rf__errf(e->buf, e->len, RF_EFORMAT,
                    "%s: header's file_size %llu is smaller than header and index (%llu)",
                    d->path, want, (unsigned long long)d->data_offset);
  if (have < want)
    return rf__errf(e->buf, e->len, RF_ETRUNC,
                    "%s: truncated: the header promises %llu bytes, the file has %llu", d->path,
                    want, have);
  if (have > want)
    return rf__errf(e->buf, e->len, RF_EFORMAT,
                    "%s: %llu unexpected bytes after offset %llu, the end the header records",
                    d->path, have - want, want);
  return RF_OK;
}

/* Entry c (of the file's index), known to be as written: does it fit the
 * tiling? expect_off is where the frame must start. */
static rf_status check_entry(rf_store *d, int64_t c, uint64_t expect_off, err_ctx *e) {
  const rf__store_entry *x = &d->index[c];
  unsigned long long at = RF__STORE_HEADER_SIZE + (unsigned long long)c * RF__STORE_ENTRY_SIZE;
  const char *what = NULL;
  if (x->rsize != d->rsize) what = "raw size is not one cell";
  else if (x->flags != 0) what = "unknown flags";
  else if (x->offset != expect_off) what = "frame does not follow the previous one";
  else if (x->csize == 0 || x->csize > ZSTD_compressBound(d->rsize)) what = "bad frame size";
  else if (x->csize > d->h.file_size - x->offset) what = "frame runs past the end of the file";
  if (!what) return RF_OK;
  return rf__errf(e->buf, e->len, RF_ECORRUPT, "%s: cell %lld index entry (offset %llu): %s",
                  d->path, (long long)c, at, what);
}

/* The frames tile the data region: each level's frames follow each other in
 * its cell order, and the levels' runs interleave. Walk the region from its
 * start: the next frame is the next one of some level (the level whose next
 * frame starts exactly here); with one level this is plain cell order. */
static rf_status check_tiling(rf_store *d, err_ctx *e) {
  int64_t head[RF_STORE_MAX_LEVELS], end[RF_STORE_MAX_LEVELS];
  uint64_t off = d->data_offset;
  rf_status s = RF_OK;
  for (int l = 0; l < d->levels; l++) {
    head[l] = d->lv[l].first;
    end[l] = d->lv[l].first + d->lv[l].grid.cells_total;
  }
  for (int64_t k = 0; k < (int64_t)d->h.cells_total && s == RF_OK; k++) {
    int pick = -1;
    for (int l = 0; l < d->levels && pick < 0; l++)
      if (head[l] < end[l] && d->index[head[l]].offset == off) pick = l;
    if (pick < 0) /* none starts here: blame the first level's next frame */
      for (int l = 0; l < d->levels && pick < 0; l++)
        if (head[l] < end[l]) pick = l;
    s = check_entry(d, head[pick], off, e);
    if (s == RF_OK) {
      const rf__store_entry *x = &d->index[head[pick]];
      d->lv[pick].sum.compressed_bytes += x->csize;
      d->lv[pick].sum.raw_bytes += x->rsize;
      off += x->csize;
      head[pick]++;
    }
  }
  if (s == RF_OK && off != d->h.file_size)
    s = rf__errf(e->buf, e->len, RF_ECORRUPT,
                 "%s: frames end at offset %llu but the file at %llu", d->path,
                 (unsigned long long)off, (unsigned long long)d->h.file_size);
  return s;
}

static void summarise(rf_store *d) {
  rf_store_info *s = &d->summary;
  s->value_lo = INFINITY;
  s->value_hi = -INFINITY;
  for (int64_t c = 0; c < d->grid.cells_total; c++) {
    const rf__store_entry *x = &d->index[c];
    s->compressed_bytes += x->csize;
    s->raw_bytes += x->rsize;
    if (x->csize > s->max_frame_bytes) s->max_frame_bytes = x->csize;
    if (x->lo == x->hi) s->constant_cells++;
    if (x->lo == 0 && x->hi == 0) s->zero_cells++;
    if (x->lo < s->value_lo) s->value_lo = x->lo;
    if (x->hi > s->value_hi) s->value_hi = x->hi;
  }
  d->max_frame = s->max_frame_bytes;
}

static rf_status read_index(rf_store *d, err_ctx *e) {
  uint64_t n = d->h.cells_total, bytes = rf__store_index_bytes(n);
  uint8_t *b = rf__malloc((size_t)bytes);
  rf_status s = RF_OK;
  d->index = rf__calloc((size_t)n, sizeof *d->index);
  if (!b || !d->index) {
    s = rf__errf(e->buf, e->len, RF_ENOMEM, "%s: no memory for the index", d->path);
    goto done;
  }
  if ((s = read_at(d, b, (size_t)bytes, RF__STORE_HEADER_SIZE, "the index", e)) != RF_OK) goto done;
  const uint8_t *t = b + bytes - 4;
  uint32_t stored = (uint32_t)t[0] | (uint32_t)t[1] << 8 | (uint32_t)t[2] << 16 |
                    (uint32_t)t[3] << 24, got = rf__store_crc(b, (size_t)bytes - 4);
  d->index_crc = stored;
  if (stored != got) {
    s = rf__errf(e->buf, e->len, RF_ECORRUPT,
                 "%s: index (offset %d, %llu bytes): checksum mismatch (stored %08x, computed "
                 "%08x)", d->path, RF__STORE_HEADER_SIZE, (unsigned long long)bytes, stored, got);
    goto done;
  }
  for (uint64_t c = 0; c < n; c++) rf__store_entry_decode(b + c * RF__STORE_ENTRY_SIZE, &d->index[c]);
  s = check_tiling(d, e);
  if (s == RF_OK && d->levels > 1) { /* keep only the level opened */
    const slevel *L = &d->lv[d->level];
    memmove(d->index, d->index + L->first, (size_t)L->grid.cells_total * sizeof *d->index);
    rf__store_entry *t = realloc(d->index, (size_t)L->grid.cells_total * sizeof *d->index);
    if (t) d->index = t;
  }
done:
  free(b);
  return s;
}

static void fill_info(rf_store *d) {
  rf_store_info *s = &d->summary;
  s->volume = d->info;
  s->version = (int)d->h.version;
  s->cell = d->grid.cell;
  s->ghost = d->grid.ghost;
  s->zstd_level = d->h.level;
  s->levels = d->levels;
  s->level = d->level;
  s->cells_total = d->grid.cells_total;
  for (int a = 0; a < 3; a++) s->ncells[a] = d->grid.ncells[a];
  s->file_bytes = d->file_size;
}

/* The level asked for: the store's geometry becomes that level's. */
static rf_status pick_level(rf_store *d, int level, err_ctx *e) {
  if (level < 0 || level >= d->levels)
    return rf__errf(e->buf, e->len, RF_ERANGE,
                    "%s: level %d asked for, but the store has %d level%s (0..%d)", d->path,
                    level, d->levels, d->levels == 1 ? "" : "s", d->levels - 1);
  d->level = level;
  d->info = d->lv[level].info;
  d->grid = d->lv[level].grid;
  return RF_OK;
}

rf_status rf_store_open(rf_store **out, const char *path, const rf_store_open_settings *set,
                       char *errbuf, size_t errlen) {
  return rf_store_open_level(out, path, 0, set, errbuf, errlen);
}

static rf_status open_level(rf_store **out, const char *path, int level,
                            const rf_store_open_settings *set, int with_index, char *errbuf,
                            size_t errlen);
static rf_status read_slice(rf_store *d, err_ctx *e);

rf_status rf_store_open_level(rf_store **out, const char *path, int level,
                             const rf_store_open_settings *set, char *errbuf, size_t errlen) {
  return open_level(out, path, level, set, 1, errbuf, errlen);
}

rf_status rf__store_open_header(rf_store **out, const char *path, char *errbuf, size_t errlen) {
  return open_level(out, path, 0, NULL, 0, errbuf, errlen);
}

static rf_status open_level(rf_store **out, const char *path, int level,
                            const rf_store_open_settings *set, int with_index, char *errbuf,
                            size_t errlen) {
  err_ctx e = {errbuf, errlen};
  rf_store *d;
  rf_status s;
  if (!out || !path) return rf__errf(errbuf, errlen, RF_EINVAL, "no store path");
  *out = NULL;
  if (!(d = rf__calloc(1, sizeof *d)) || !(d->path = strdup(path))) {
    free(d);
    return rf__errf(errbuf, errlen, RF_ENOMEM, "out of memory");
  }
  d->fd = -1;
  rf__store_io_resolve(set ? set->io : NULL, &d->io);
  d->lock_ok = pthread_mutex_init(&d->lock, NULL) == 0;
  d->one_lock_ok = pthread_mutex_init(&d->one_lock, NULL) == 0;
  if (!d->lock_ok || !d->one_lock_ok) {
    s = rf__errf(errbuf, errlen, RF_ETHREAD, "mutex");
    goto fail;
  }
  if ((s = open_file(d, &e)) != RF_OK || (s = read_header(d, &e)) != RF_OK ||
      (s = check_header(d, &e)) != RF_OK || (s = check_size(d, &e)) != RF_OK ||
      (s = pick_level(d, level, &e)) != RF_OK)
    goto fail;
  if (with_index &&
      (s = set && set->index_slice ? read_slice(d, &e) : read_index(d, &e)) != RF_OK)
    goto fail;
  if (!with_index) { /* the header's geometry alone */
    fill_info(d);
    *out = d;
    return RF_OK;
  }
  summarise(d);
  fill_info(d);
  *out = d;
  return RF_OK;
fail:
  rf_store_close(&d);
  return s;
}

void rf_store_close(rf_store **dp) {
  rf_store *d = dp ? *dp : NULL;
  if (!d) return;
  if (d->fd >= 0) d->io.close(d->fd);
  for (int l = 0; l < RF_STORE_MAX_LEVELS; l++) rf_store_close(&d->sib[l]);
  if (d->lock_ok) pthread_mutex_destroy(&d->lock);
  if (d->one_ready) rf__store_scratch_free(&d->one);
  if (d->one_lock_ok) pthread_mutex_destroy(&d->one_lock);
  free(d->index);
  free(d->path);
  free(d);
  *dp = NULL;
}

void rf_store_get_info(const rf_store *d, rf_store_info *out) { *out = d->summary; }

rf_status rf_store_get_level_info(const rf_store *d, int level, rf_store_level_info *out) {
  if (!d || !out) return RF_EINVAL;
  if (level < 0 || level >= d->levels) return RF_ERANGE;
  *out = d->lv[level].sum;
  return RF_OK;
}
rf__store_scratch *rf__store_take_scratch(rf_store *d) {
  if (!d->one_lock_ok || pthread_mutex_trylock(&d->one_lock) != 0) return NULL;
  if (!d->one_ready) d->one_ready = rf__store_scratch_init(d, &d->one) == RF_OK;
  if (d->one_ready) return &d->one;
  pthread_mutex_unlock(&d->one_lock);
  return NULL;
}

void rf__store_give_scratch(rf_store *d) { pthread_mutex_unlock(&d->one_lock); }

const rf_grid *rf_store_grid(const rf_store *d) { return &d->grid; }
const char *rf_store_path(const rf_store *d) { return d->path; }
int rf__store_fd(const rf_store *d) { return d->fd; }

/* Only the opened level's slice of the index, each entry checked on its
 * own (its frame inside the file and one cell raw), with no CRC over the
 * whole index and no tiling walk: for a file whose full open has checked
 * those. It costs the level's entries, not the whole index again. The
 * index's stored CRC is read as it stands (rf_store_identity names it). */
static rf_status read_slice(rf_store *d, err_ctx *e) {
  const int64_t n = d->grid.cells_total, first = d->lv[d->level].first;
  uint8_t *b = NULL, t[4];
  const uint64_t crc_at = RF__STORE_HEADER_SIZE + rf__store_index_bytes(d->h.cells_total) - 4;
  rf_status s = read_at(d, t, 4, crc_at, "the index", e);
  if (s != RF_OK) return s;
  d->index_crc = (uint32_t)t[0] | (uint32_t)t[1] << 8 | (uint32_t)t[2] << 16 | (uint32_t)t[3] << 24;
  if (!(b = rf__malloc((size_t)n * RF__STORE_ENTRY_SIZE)) ||
      !(d->index = rf__calloc((size_t)n, sizeof *d->index)))
    s = rf__errf(e->buf, e->len, RF_ENOMEM, "%s: no memory for the index", d->path);
  if (s == RF_OK)
    s = read_at(d, b, (size_t)n * RF__STORE_ENTRY_SIZE,
                RF__STORE_HEADER_SIZE + (uint64_t)first * RF__STORE_ENTRY_SIZE, "the index", e);
  for (int64_t c = 0; s == RF_OK && c < n; c++) {
    rf__store_entry *x = &d->index[c];
    rf__store_entry_decode(b + c * RF__STORE_ENTRY_SIZE, x);
    if (x->rsize != d->rsize || x->flags != 0 || x->csize == 0 ||
        x->csize > ZSTD_compressBound(d->rsize) || x->offset < d->data_offset ||
        x->offset > d->h.file_size || x->csize > d->h.file_size - x->offset)
      s = rf__errf(e->buf, e->len, RF_ECORRUPT, "%s: level %d cell %lld: bad index entry",
                   d->path, d->level, (long long)c);
  }
  free(b);
  return s;
}

/* Level `level` of p's file, from what p's open already checked (the
 * header, the whole index's CRC and tiling): its own descriptor, and only
 * that level's slice of the index read (read_slice). The file must still be
 * the size p saw. */
static rf_status open_sibling(rf_store *p, int level, rf_store **out, err_ctx *e) {
  rf_store *d = rf__malloc(sizeof *d);
  if (!d) return rf__errf(e->buf, e->len, RF_ENOMEM, "out of memory");
  *d = *p;
  d->fd = -1;
  d->index = NULL;
  d->last_err[0] = '\0';
  memset(d->sib, 0, sizeof d->sib);
  memset(&d->summary, 0, sizeof d->summary);
  d->path = strdup(p->path);
  d->one_ready = 0;
  d->lock_ok = d->path && pthread_mutex_init(&d->lock, NULL) == 0;
  d->one_lock_ok = d->lock_ok && pthread_mutex_init(&d->one_lock, NULL) == 0;
  rf_status s = d->one_lock_ok ? RF_OK : rf__errf(e->buf, e->len, RF_ENOMEM, "out of memory");
  if (s == RF_OK) s = open_file(d, e);
  if (s == RF_OK && d->file_size != p->file_size)
    s = rf__errf(e->buf, e->len, RF_ECORRUPT, "%s: the file changed size since it was opened",
                 d->path);
  if (s == RF_OK) s = pick_level(d, level, e);
  if (s == RF_OK) s = read_slice(d, e);
  if (s != RF_OK) {
    rf_store_close(&d);
    return s;
  }
  summarise(d);
  fill_info(d);
  *out = d;
  return RF_OK;
}

rf_status rf__store_sibling(rf_store *d, int level, rf_store **out, char *errbuf, size_t errlen) {
  *out = NULL;
  if (level < 0 || level >= d->levels)
    return rf__errf(errbuf, errlen, RF_ERANGE,
                    "%s: level %d asked for, but the store has %d level%s (0..%d)", d->path,
                    level, d->levels, d->levels == 1 ? "" : "s", d->levels - 1);
  rf_status s = RF_OK;
  pthread_mutex_lock(&d->lock);
  if (!d->sib[level]) {
    err_ctx e = {errbuf, errlen};
    s = open_sibling(d, level, &d->sib[level], &e);
  }
  *out = d->sib[level];
  pthread_mutex_unlock(&d->lock);
  return s;
}
const char *rf__store_path(const rf_store *d) { return d->path; }
const rf_store_io *rf__store_io(const rf_store *d) { return &d->io; }
rf_dtype rf__store_dtype(const rf_store *d) { return d->info.dtype; }
size_t rf__store_raw_bytes(const rf_store *d) { return d->rsize; }

const rf__store_entry *rf__store_entry_at(const rf_store *d, int64_t cell) {
  return &d->index[cell];
}

void rf_store_identity(const rf_store *d, uint8_t digest[32]) {
  /* "RFB" and the format version, the header's and the index's CRC-32, the
   * file size and the cell count. The header CRC covers the shape, type,
   * spacing and cell edge; the index CRC covers every frame's CRC-32, size
   * and value range, so two stores with equal identities hold the same
   * cells unless a frame collides with its own CRC. The level opened is
   * part of it: two levels of one file are two different volumes. */
  uint64_t w[4] = {(uint64_t)0x524642u << 32 | (uint64_t)d->level << 16 | (uint64_t)d->h.version,
                   (uint64_t)d->header_crc << 32 | d->index_crc, d->file_size,
                   d->h.cells_total};
  for (int i = 0; i < 4; i++)
    for (int b = 0; b < 8; b++) digest[8 * i + b] = (uint8_t)(w[i] >> (8 * b));
}

void rf_store_cell_range(const rf_store *d, int64_t cell, float *lo, float *hi) {
  *lo = d->index[cell].lo;
  *hi = d->index[cell].hi;
}

rf_status rf_store_drop_cache(rf_store *d) {
  if (!d) return RF_EINVAL;
  return d->io.fadvise(d->fd, 0, 0, POSIX_FADV_DONTNEED) == 0 ? RF_OK : RF_EIO;
}

void rf__store_note_error(rf_store *d, const char *line) {
  pthread_mutex_lock(&d->lock);
  if (!d->last_err[0]) snprintf(d->last_err, sizeof d->last_err, "%s", line);
  pthread_mutex_unlock(&d->lock);
}

void rf_store_last_error(rf_store *d, char *buf, size_t len) {
  if (!buf || !len) return;
  pthread_mutex_lock(&d->lock);
  snprintf(buf, len, "%s", d->last_err);
  pthread_mutex_unlock(&d->lock);
}
