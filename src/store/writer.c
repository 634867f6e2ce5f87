/* The streaming store writer. Planes arrive in z order into a buffer of at
 * most E + 2G planes; as soon as it covers a layer of cells (all cells with
 * the same cz, a contiguous id range) the layer is cut with rf_cell_extract,
 * converted to the native type and compressed by T threads, then written in
 * id order. With levels, each level has such a buffer of its own dims, and
 * every second plane a level receives makes, with the one before it, a plane
 * of the next level (rf__level_down), which that level takes the same way:
 * a cascade, plane by plane, so the bytes of the file depend only on the
 * planes, never on how they are fed. Each level's frames are in its cell
 * order; the levels' frames interleave in the order their layers complete.
 * A layer's index entries are written with its frames, to their place in
 * the index (which precedes the frames); the index's CRC is combined from
 * the layers' CRCs at the end, so the index is never held whole.
 * Memory: per level the plane buffer, one pending plane and one layer of
 * compressed frames and of entries (about 1.33 x level 0's, all levels
 * together), plus T cells of scratch, whatever the volume's depth: nothing
 * grows with the number of cells. The file is a temporary until finish
 * renames it.
 */
#include <errno.h>
#include <fcntl.h>
#include <stdatomic.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>
#include <zstd.h>

#include "store/store_internal.h"

typedef struct wctx {
  float *f;       /* one cell of floats */
  uint8_t *raw;   /* the same cell, native */
  uint8_t *out;   /* ZSTD_compressBound(raw) */
  ZSTD_CCtx *cctx;
} wctx;

/* One resolution level being written. */
typedef struct wlevel {
  rf_volume_info info;
  rf_grid grid;
  size_t plane_bytes;
  uint8_t *buf;                 /* planes [buf_z0, buf_z0 + buf_nz) */
  int64_t buf_z0, buf_nz, cap_planes, z_in;
  int next_layer;
  int64_t layer_cells;
  int64_t first;                /* its first entry in the index */
  uint8_t **frames;             /* one layer's compressed frames */
  rf__store_entry *ents;        /* and their index entries */
  uint32_t *layer_crc;          /* the CRC of each written layer's encoded entries */
  uint8_t *pend;                /* the plane waiting for its pair (levels below follow) */
  int have_pend;
  uint8_t *in;                  /* the plane made for this level from the one above (l > 0) */
} wlevel;

struct rf_store_writer {
  rf_store_io io;
  char *path, *tmp;
  char *dest;     /* path with symlinks followed: what the rename replaces */
  int in_place;   /* dest is a character device or FIFO: copied there at the end */
  int tmp_slot;   /* in the temporaries' registry (rf_output_remove_temporaries) */
  int fd;
  rf_volume_info info;
  rf_grid grid;                 /* level 0's */
  int zstd_level, threads, version, nlevels;
  wlevel lv[RF_STORE_MAX_LEVELS];
  size_t vsize, rsize, bound;
  int64_t cells_total;          /* all levels */
  uint8_t *ebuf;                /* one layer of level 0's entries, encoded */
  uint64_t data_offset, data_end;
  wctx *ctx;
  rf_status failed;
  int finished;
  char err[512];
};

/* One layer's compression job, shared by its threads. */
typedef struct layer_job {
  rf_store_writer *w;
  wlevel *L;
  int64_t first;
  atomic_llong next;
  atomic_int status;
} layer_job;

void rf_store_writer_settings_default(rf_store_writer_settings *s) {
  memset(s, 0, sizeof *s);
  s->cell = 16;
  s->zstd_level = 3;
  s->threads = 0;
  s->levels = 1;
}

static rf_status fail(rf_store_writer *w, rf_status s, char *errbuf, size_t errlen) {
  if (w->failed == RF_OK) w->failed = s;
  if (errbuf && errlen) snprintf(errbuf, errlen, "%s", w->err);
  return s;
}

static int default_threads(int t) {
  if (t > 0) return t > 256 ? 256 : t;
  long n = sysconf(_SC_NPROCESSORS_ONLN);
  return n < 1 ? 1 : (n > 256 ? 256 : (int)n);
}

static rf_status check_settings(const rf_store_writer_settings *s, char *errbuf, size_t errlen) {
  if (s->cell < 2 || s->cell > 1024)
    return rf__errf(errbuf, errlen, RF_ERANGE, "cell edge %d is outside 2..1024", s->cell);
  if (s->zstd_level < ZSTD_minCLevel() || s->zstd_level > ZSTD_maxCLevel())
    return rf__errf(errbuf, errlen, RF_ERANGE, "zstd level %d is outside %d..%d", s->zstd_level,
                    ZSTD_minCLevel(), ZSTD_maxCLevel());
  if (s->threads < 0)
    return rf__errf(errbuf, errlen, RF_ERANGE, "thread count %d is negative", s->threads);
  if (s->format_version != 0 && s->format_version != 1 &&
      s->format_version != RF_STORE_FORMAT_VERSION)
    return rf__errf(errbuf, errlen, RF_ERANGE, "format version %d is not 1 or %d",
                    s->format_version, RF_STORE_FORMAT_VERSION);
  if (s->levels != RF_STORE_LEVELS_AUTO && (s->levels < 0 || s->levels > RF_STORE_MAX_LEVELS))
    return rf__errf(errbuf, errlen, RF_ERANGE, "%d levels asked for: want 1..%d or auto",
                    s->levels, RF_STORE_MAX_LEVELS);
  if (s->format_version == 1 && s->levels != 0 && s->levels != 1)
    return rf__errf(errbuf, errlen, RF_EINVAL, "format version 1 holds one level, not %d",
                    s->levels);
  return RF_OK;
}

/* rf__tmp_create's step for the store: a new file through the I/O seam. */
static int create_tmp(void *ctx, const char *tmp) {
  rf_store_writer *w = ctx;
  w->fd = w->io.open(tmp, O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0644);
  return w->fd >= 0 ? 0 : -1;
}

/* The temporary: beside the destination, so the rename is atomic; for a
 * device or a FIFO (written in place, sequentially, once complete) in
 * TMPDIR. A replaced file's mode is kept. */
static rf_status open_tmp(rf_store_writer *w) {
  rf__out_kind_t kind;
  unsigned mode;
  char line[sizeof w->err];
  if (!(w->dest = rf__out_resolve(w->path))) {
    snprintf(w->err, sizeof w->err, "%s: cannot create: %s", w->path, strerror(errno));
    return errno == ENOMEM ? RF_ENOMEM : RF_EWRITE;
  }
  if (rf__out_kind(w->dest, w->path, &kind, &mode, line, sizeof line) != RF_OK) {
    snprintf(w->err, sizeof w->err, "%s", line);
    return RF_EWRITE;
  }
  w->in_place = kind == RF__OUT_IN_PLACE;
  const char *tdir = getenv("TMPDIR");
  if (!tdir || !*tdir) tdir = "/tmp";
  size_t len = strlen(w->in_place ? tdir : w->dest) + 48;
  w->tmp = rf__malloc(len);
  if (!w->tmp) return RF_ENOMEM;
  char base[4200];
  snprintf(base, sizeof base, "%s/rf-store", tdir);
  int e = rf__tmp_create(w->in_place ? base : w->dest, 1000, NULL, w->tmp, len, create_tmp, w,
                         &w->tmp_slot);
  if (e == 0 && w->fd >= 0) {
    if (kind == RF__OUT_REPLACE) (void)fchmod(w->fd, (mode_t)mode);
    return RF_OK;
  }
  snprintf(w->err, sizeof w->err, "%s: cannot create: %s", w->path, strerror(e));
  free(w->tmp);
  w->tmp = NULL;
  return RF_EWRITE;
}

/* A finished store into a device or FIFO: its bytes in order. */
static int copy_in_place(rf_store_writer *w) {
  int in = w->io.open(w->tmp, O_RDONLY | O_CLOEXEC, 0), out = -1, ok = 0;
  char buf[1 << 16];
  if (in >= 0 && (out = rf__open_in_place(w->dest)) >= 0) {
    off_t off = 0;
    for (;;) {
      ssize_t n = w->io.pread(in, buf, sizeof buf, off);
      if (n < 0 && errno == EINTR) continue;
      if (n <= 0) {
        ok = n == 0;
        break;
      }
      off += n;
      ssize_t done = 0;
      while (done < n) {
        ssize_t k = write(out, buf + done, (size_t)(n - done));
        if (k < 0 && errno == EINTR) continue;
        if (k <= 0) break;
        done += k;
      }
      if (done < n) break;
    }
  }
  int e = errno;
  if (out >= 0 && close(out) != 0 && ok) ok = 0, e = errno;
  if (in >= 0) w->io.close(in);
  errno = e;
  return ok ? 0 : -1;
}

static rf_status alloc_ctx(rf_store_writer *w) {
  w->ctx = rf__calloc((size_t)w->threads, sizeof *w->ctx);
  w->ebuf = rf__malloc((size_t)w->lv[0].layer_cells * RF__STORE_ENTRY_SIZE);
  if (!w->ctx || !w->ebuf) return RF_ENOMEM;
  for (int t = 0; t < w->threads; t++) {
    wctx *c = &w->ctx[t];
    c->f = rf__malloc(w->grid.cell_values * sizeof(float));
    c->raw = rf__malloc(w->rsize);
    c->out = rf__malloc(w->bound);
    c->cctx = ZSTD_createCCtx();
    if (!c->f || !c->raw || !c->out || !c->cctx) return RF_ENOMEM;
  }
  return RF_OK;
}

/* One level's buffers (level 0 receives its planes from the caller, so it
 * has no in). */
static rf_status setup_level(rf_store_writer *w, wlevel *L, int l) {
  size_t xy, fb;
  L->layer_cells = (int64_t)L->grid.ncells[0] * L->grid.ncells[1];
  if (rf__mul_size((size_t)L->info.dims[0], (size_t)L->info.dims[1], &xy) ||
      rf__mul_size(xy, w->vsize, &L->plane_bytes))
    return RF_EOVERFLOW;
  L->cap_planes = L->grid.cell + 2 * L->grid.ghost;
  if (L->cap_planes > L->info.dims[2]) L->cap_planes = L->info.dims[2];
  if (rf__mul_size(L->plane_bytes, (size_t)L->cap_planes, &fb)) return RF_EOVERFLOW;
  L->buf = rf__malloc(fb);
  L->frames = rf__calloc((size_t)L->layer_cells, sizeof *L->frames);
  L->ents = rf__calloc((size_t)L->layer_cells, sizeof *L->ents);
  L->layer_crc = rf__calloc((size_t)L->grid.ncells[2], sizeof *L->layer_crc);
  L->pend = rf__malloc(L->plane_bytes);
  L->in = l > 0 ? rf__malloc(L->plane_bytes) : NULL;
  return L->buf && L->frames && L->ents && L->layer_crc && L->pend && (l == 0 || L->in)
             ? RF_OK : RF_ENOMEM;
}

/* The levels' geometry, sizes and buffers, once level 0's grid is known. */
static rf_status setup(rf_store_writer *w, int cell) {
  size_t fb;
  w->vsize = rf_dtype_size(w->info.dtype);
  if (rf__mul_size(w->grid.cell_values, w->vsize, &w->rsize) ||
      rf__mul_size(w->grid.cell_values, sizeof(float), &fb))
    return RF_EOVERFLOW;
  w->bound = ZSTD_compressBound(w->rsize);
  w->cells_total = 0;
  for (int l = 0; l < w->nlevels; l++) {
    wlevel *L = &w->lv[l];
    rf_status st = rf_level_info(&w->info, l, &L->info);
    if (st == RF_OK) st = rf_grid_init(&L->grid, &L->info, cell);
    if (st != RF_OK) {
      snprintf(w->err, sizeof w->err, "%s: level %d of a %lldx%lldx%lld volume is unusable: %s",
               w->path, l, (long long)w->info.dims[0], (long long)w->info.dims[1],
               (long long)w->info.dims[2], rf_strerror(st));
      return st;
    }
    L->first = w->cells_total;
    w->cells_total += L->grid.cells_total;
    if (w->cells_total > INT32_MAX) return RF_EOVERFLOW;
    if ((st = setup_level(w, L, l)) != RF_OK) return st;
  }
  if (w->threads > w->lv[0].layer_cells) w->threads = (int)w->lv[0].layer_cells;
  w->data_offset = RF__STORE_HEADER_SIZE + rf__store_index_bytes((uint64_t)w->cells_total);
  w->data_end = w->data_offset;
  return alloc_ctx(w);
}

rf_status rf_store_writer_open(rf_store_writer **out, const char *path,
                              const rf_volume_info *info, const rf_store_writer_settings *s,
                              char *errbuf, size_t errlen) {
  rf_store_writer_settings def;
  rf_store_writer *w = NULL;
  rf_status st;
  if (!out) return rf__errf(errbuf, errlen, RF_EINVAL, "no output pointer");
  *out = NULL;
  if (!path || !info) return rf__errf(errbuf, errlen, RF_EINVAL, "no path or volume info");
  if (!s) rf_store_writer_settings_default(&def), s = &def;
  if ((st = check_settings(s, errbuf, errlen)) != RF_OK) return st;
  if ((st = rf_volume_info_check(info)) != RF_OK)
    return rf__errf(errbuf, errlen, st, "%s: bad volume description: %s", path, rf_strerror(st));
  w = rf__calloc(1, sizeof *w);
  if (!w) return rf__errf(errbuf, errlen, RF_ENOMEM, "out of memory");
  w->fd = -1;
  w->tmp_slot = -1;
  w->info = *info;
  w->zstd_level = s->zstd_level;
  w->threads = default_threads(s->threads);
  w->version = s->format_version ? s->format_version : RF_STORE_FORMAT_VERSION;
  w->nlevels = s->levels == RF_STORE_LEVELS_AUTO ? rf_levels_auto(info->dims, s->cell)
               : s->levels > 1 ? s->levels : 1;
  rf__store_io_resolve(s->io, &w->io);
  if (!(w->path = strdup(path))) { st = RF_ENOMEM; goto fail; }
  if ((st = rf_grid_init(&w->grid, info, s->cell)) != RF_OK) {
    snprintf(w->err, sizeof w->err, "%s: cannot cut into cells of %d: %s", path, s->cell,
             rf_strerror(st));
    goto fail;
  }
  if (w->nlevels > rf_levels_max(info->dims)) {
    snprintf(w->err, sizeof w->err,
             "%s: %d levels asked for, but a %lldx%lldx%lld volume has at most %d (down to one "
             "voxel)", path, w->nlevels, (long long)info->dims[0], (long long)info->dims[1],
             (long long)info->dims[2], rf_levels_max(info->dims));
    st = RF_ERANGE;
    goto fail;
  }
  if ((st = setup(w, s->cell)) != RF_OK) {
    if (!w->err[0]) snprintf(w->err, sizeof w->err, "%s: %s", path, rf_strerror(st));
    goto fail;
  }
  if ((st = open_tmp(w)) != RF_OK) goto fail;
  *out = w;
  return RF_OK;
fail:
  if (errbuf && errlen) snprintf(errbuf, errlen, "%s", w->err[0] ? w->err : rf_strerror(st));
  rf_store_writer_close(&w);
  return st;
}

/* Cell first + i of level L: frame i and entry i of its layer. */
static rf_status compress_cell(rf_store_writer *w, wlevel *L, wctx *c, int64_t first, int64_t i) {
  rf__store_entry *e = &L->ents[i];
  uint8_t **frame = &L->frames[i];
  int64_t cell = first + i;
  size_t n = w->grid.cell_values, z;
  rf_status st = rf_cell_extract(&L->grid, w->info.dtype, L->buf, L->buf_z0, L->buf_nz, cell,
                                 c->f);
  if (st != RF_OK) return st;
  rf_values_minmax(c->f, n, &e->lo, &e->hi);
  rf__store_to_native(w->info.dtype, c->f, n, c->raw);
  z = ZSTD_compressCCtx(c->cctx, c->out, w->bound, c->raw, w->rsize, w->zstd_level);
  if (ZSTD_isError(z)) return RF_ECOMPRESS;
  if (!(*frame = rf__malloc(z))) return RF_ENOMEM;
  memcpy(*frame, c->out, z);
  e->csize = z;
  e->rsize = w->rsize;
  e->crc = rf__store_crc(*frame, z);
  e->flags = 0;
  return RF_OK;
}

static void run_layer(layer_job *j, wctx *c) {
  rf_store_writer *w = j->w;
  wlevel *L = j->L;
  for (;;) {
    long long i = atomic_fetch_add(&j->next, 1);
    if (i >= L->layer_cells || atomic_load(&j->status) != RF_OK) return;
    rf_status st = compress_cell(w, L, c, j->first, i);
    if (st != RF_OK) {
      int expect = RF_OK;
      atomic_compare_exchange_strong(&j->status, &expect, (int)st);
    }
  }
}

typedef struct thread_arg {
  layer_job *job;
  wctx *ctx;
} thread_arg;

static void *layer_thread(void *p) {
  thread_arg *a = p;
  run_layer(a->job, a->ctx);
  return NULL;
}

/* Compress the layer's cells on w->threads threads (the caller is one). */
static rf_status compress_layer(rf_store_writer *w, wlevel *L, int64_t first) {
  layer_job job = {.w = w, .L = L, .first = first};
  pthread_t tid[256];
  thread_arg args[256];
  int started = 0;
  atomic_init(&job.next, 0);
  atomic_init(&job.status, RF_OK);
  for (int t = 1; t < w->threads; t++) {
    args[t] = (thread_arg){&job, &w->ctx[t]};
    if (pthread_create(&tid[t], NULL, layer_thread, &args[t]) != 0) break;
    started = t;
  }
  run_layer(&job, &w->ctx[0]);
  for (int t = 1; t <= started; t++) pthread_join(tid[t], NULL);
  return (rf_status)atomic_load(&job.status);
}

/* Layer cz's frames at the end of the data, then its entries to their
 * place in the index. */
static rf_status write_layer(rf_store_writer *w, wlevel *L, int cz) {
  int64_t first = (int64_t)cz * L->layer_cells;
  size_t eb = (size_t)L->layer_cells * RF__STORE_ENTRY_SIZE;
  uint64_t at = RF__STORE_HEADER_SIZE + (uint64_t)(L->first + first) * RF__STORE_ENTRY_SIZE;
  for (int64_t i = 0; i < L->layer_cells; i++) {
    rf__store_entry *e = &L->ents[i];
    e->offset = w->data_end;
    if (rf__store_pwrite_full(&w->io, w->fd, L->frames[i], e->csize, e->offset) != 0) {
      snprintf(w->err, sizeof w->err, "%s: cannot write %s at offset %llu: %s", w->path, w->tmp,
               (unsigned long long)e->offset, strerror(errno));
      return RF_EWRITE;
    }
    w->data_end += e->csize;
    free(L->frames[i]);
    L->frames[i] = NULL;
  }
  for (int64_t i = 0; i < L->layer_cells; i++)
    rf__store_entry_encode(&L->ents[i], w->ebuf + (size_t)i * RF__STORE_ENTRY_SIZE);
  L->layer_crc[cz] = rf__store_crc(w->ebuf, eb);
  if (rf__store_pwrite_full(&w->io, w->fd, w->ebuf, eb, at) != 0) {
    snprintf(w->err, sizeof w->err, "%s: cannot write the index of a cell layer to %s at offset %llu: %s",
             w->path, w->tmp, (unsigned long long)at, strerror(errno));
    return RF_EWRITE;
  }
  return RF_OK;
}

static void free_frames(wlevel *L) {
  for (int64_t i = 0; L->frames && i < L->layer_cells; i++) {
    free(L->frames[i]);
    L->frames[i] = NULL;
  }
}

/* Emit layer cz of level L, then drop the planes no later layer needs. */
static rf_status emit_layer(rf_store_writer *w, wlevel *L, int cz) {
  int64_t first = (int64_t)cz * L->layer_cells, zlo, zhi, keep;
  rf_status st = compress_layer(w, L, first);
  if (st != RF_OK) {
    snprintf(w->err, sizeof w->err, "%s: compressing cell layer %d%s: %s", w->path, cz,
             L == w->lv ? "" : " of a coarser level", rf_strerror(st));
    free_frames(L);
    return st;
  }
  if ((st = write_layer(w, L, cz)) != RF_OK) {
    free_frames(L);
    return st;
  }
  L->next_layer = cz + 1;
  if (L->next_layer >= L->grid.ncells[2]) return RF_OK;
  rf_cell_z_range(&L->grid, first + L->layer_cells, &zlo, &zhi);
  keep = L->buf_z0 + L->buf_nz - zlo;
  if (keep > 0)
    memmove(L->buf, L->buf + (size_t)(zlo - L->buf_z0) * L->plane_bytes,
            (size_t)keep * L->plane_bytes);
  L->buf_z0 = zlo;
  L->buf_nz = keep > 0 ? keep : 0;
  return RF_OK;
}

static int layer_ready(const wlevel *L) {
  int64_t zlo, zhi;
  if (L->next_layer >= L->grid.ncells[2]) return 0;
  rf_cell_z_range(&L->grid, (int64_t)L->next_layer * L->layer_cells, &zlo, &zhi);
  return L->buf_z0 + L->buf_nz >= zhi;
}

/* One plane p of level l: into its buffer; paired with the pending one into
 * a plane of level l + 1 (which takes it the same way); then every layer of
 * level l it completes is written. */
static rf_status feed(rf_store_writer *w, int l, const uint8_t *p) {
  wlevel *L = &w->lv[l];
  uint8_t *q = L->buf + (size_t)L->buf_nz * L->plane_bytes;
  rf_status st = RF_OK;
  memcpy(q, p, L->plane_bytes);
  L->buf_nz++;
  L->z_in++;
  if (l + 1 < w->nlevels) {
    if (!L->have_pend) {
      memcpy(L->pend, q, L->plane_bytes);
      L->have_pend = 1;
    } else {
      rf__level_down(w->info.dtype, L->pend, q, L->info.dims[0], L->info.dims[1], w->lv[l + 1].in);
      L->have_pend = 0;
      if ((st = feed(w, l + 1, w->lv[l + 1].in)) != RF_OK) return st;
    }
  }
  while (st == RF_OK && layer_ready(L)) st = emit_layer(w, L, L->next_layer);
  return st;
}

rf_status rf_store_writer_put(rf_store_writer *w, const void *planes, int64_t nz, char *errbuf,
                             size_t errlen) {
  const uint8_t *p = planes;
  if (!w || (!planes && nz > 0) || nz < 0)
    return rf__errf(errbuf, errlen, RF_EINVAL, "bad writer arguments");
  if (w->failed != RF_OK) return fail(w, w->failed, errbuf, errlen);
  if (w->finished || nz > w->info.dims[2] - w->lv[0].z_in) {
    snprintf(w->err, sizeof w->err, "%s: %lld planes given past the volume's %lld", w->path,
             (long long)(w->lv[0].z_in + nz - w->info.dims[2]), (long long)w->info.dims[2]);
    return fail(w, RF_ERANGE, errbuf, errlen);
  }
  for (int64_t k = 0; k < nz; k++, p += w->lv[0].plane_bytes) {
    rf_status st = feed(w, 0, p);
    if (st != RF_OK) return fail(w, st, errbuf, errlen);
  }
  return RF_OK;
}

/* After level 0's last plane: a level left with an odd plane pairs it with
 * itself (the clamp), top down, so every level receives all its planes. */
static rf_status flush_levels(rf_store_writer *w) {
  for (int l = 0; l + 1 < w->nlevels; l++) {
    wlevel *L = &w->lv[l];
    if (!L->have_pend) continue;
    rf__level_down(w->info.dtype, L->pend, L->pend, L->info.dims[0], L->info.dims[1],
                   w->lv[l + 1].in);
    L->have_pend = 0;
    rf_status st = feed(w, l + 1, w->lv[l + 1].in);
    if (st != RF_OK) return st;
  }
  for (int l = 0; l < w->nlevels; l++)
    if (w->lv[l].z_in != w->lv[l].info.dims[2] || w->lv[l].next_layer != w->lv[l].grid.ncells[2]) {
      snprintf(w->err, sizeof w->err, "%s: level %d received %lld of %lld planes", w->path, l,
               (long long)w->lv[l].z_in, (long long)w->lv[l].info.dims[2]);
      return RF_EINVAL;
    }
  return RF_OK;
}

/* The entries are in place (write_layer): the index's CRC after them, made
 * from the layers' CRCs in index order (level by level, layer by layer). */
static rf_status write_index(rf_store_writer *w) {
  uint32_t crc = 0;
  uint8_t b[4];
  for (int l = 0; l < w->nlevels; l++) {
    const wlevel *L = &w->lv[l];
    for (int64_t cz = 0; cz < L->grid.ncells[2]; cz++)
      crc = rf__store_crc_combine(crc, L->layer_crc[cz],
                                  (uint64_t)L->layer_cells * RF__STORE_ENTRY_SIZE);
  }
  for (int i = 0; i < 4; i++) b[i] = (uint8_t)(crc >> (8 * i));
  uint64_t at = RF__STORE_HEADER_SIZE + (uint64_t)w->cells_total * RF__STORE_ENTRY_SIZE;
  return rf__store_pwrite_full(&w->io, w->fd, b, sizeof b, at) ? RF_EWRITE : RF_OK;
}

static rf_status write_header(rf_store_writer *w) {
  rf__store_header h = {0};
  uint8_t b[RF__STORE_HEADER_SIZE];
  h.version = (uint32_t)w->version;
  h.header_size = RF__STORE_HEADER_SIZE;
  h.dtype = (uint32_t)w->info.dtype;
  h.cell = (uint32_t)w->grid.cell;
  h.ghost = (uint32_t)w->grid.ghost;
  h.compression = RF__STORE_ZSTD;
  h.level = w->zstd_level;
  for (int a = 0; a < 3; a++) {
    h.ncells[a] = (uint32_t)w->grid.ncells[a];
    h.dims[a] = w->info.dims[a];
    h.spacing[a] = w->info.spacing[a];
  }
  h.cells_total = (uint64_t)w->cells_total;
  h.index_offset = RF__STORE_HEADER_SIZE;
  h.file_size = w->data_end;
  h.levels = w->version == 1 ? 0 : (uint32_t)w->nlevels; /* version 1: flags, 0 */
  rf__store_header_encode(&h, b);
  return rf__store_pwrite_full(&w->io, w->fd, b, sizeof b, 0) ? RF_EWRITE : RF_OK;
}

/* Make the rename itself durable; a failure here loses nothing. */
static void sync_dir(rf_store_writer *w) {
  char *dir = strdup(w->dest), *slash;
  if (!dir) return;
  slash = strrchr(dir, '/');
  if (slash) slash == dir ? (void)(slash[1] = 0) : (void)(*slash = 0);
  int fd = w->io.open(slash ? dir : ".", O_RDONLY | O_CLOEXEC, 0);
  if (fd >= 0) {
    w->io.fsync(fd);
    w->io.close(fd);
  }
  free(dir);
}

static rf_status flush_fail(rf_store_writer *w) {
  snprintf(w->err, sizeof w->err, "%s: cannot flush %s: %s", w->path, w->tmp, strerror(errno));
  return RF_EWRITE;
}

/* Frames and index reach the disk before the header that makes the file a
 * store, and the whole file before the rename that makes it the target. */
static rf_status commit(rf_store_writer *w) {
  rf_status st = write_index(w);
  if (st == RF_OK && w->io.fsync(w->fd) != 0) return flush_fail(w);
  if (st == RF_OK) st = write_header(w);
  if (st != RF_OK) {
    snprintf(w->err, sizeof w->err, "%s: cannot write index or header to %s: %s", w->path,
             w->tmp, st == RF_ENOMEM ? "out of memory" : strerror(errno));
    return st;
  }
  int bad = w->io.fsync(w->fd) != 0, e = errno;
  /* close releases the descriptor even when it fails (POSIX leaves it
   * unspecified, Linux always frees it): never close it a second time. */
  if (w->io.close(w->fd) != 0 && !bad) bad = 1, e = errno;
  w->fd = -1;
  if (bad) {
    snprintf(w->err, sizeof w->err, "%s: cannot flush %s: %s", w->path, w->tmp, strerror(e));
    return RF_EWRITE;
  }
  if (w->in_place) {
    if (copy_in_place(w) != 0) {
      snprintf(w->err, sizeof w->err, "%s: cannot write: %s", w->path,
               errno == EPIPE ? "no process reads the FIFO" : strerror(errno));
      return RF_EWRITE;
    }
    w->io.unlink(w->tmp);
    return RF_OK;
  }
  if (w->io.rename(w->tmp, w->dest) != 0) {
    snprintf(w->err, sizeof w->err, "%s: cannot rename %s into place: %s", w->path, w->tmp,
             strerror(errno));
    return RF_EWRITE;
  }
  sync_dir(w);
  return RF_OK;
}

rf_status rf_store_writer_finish(rf_store_writer *w, char *errbuf, size_t errlen) {
  rf_status st;
  if (!w) return rf__errf(errbuf, errlen, RF_EINVAL, "no writer");
  if (w->failed != RF_OK) return fail(w, w->failed, errbuf, errlen);
  if (w->finished) return RF_OK;
  if (w->lv[0].z_in != w->info.dims[2]) {
    snprintf(w->err, sizeof w->err, "%s: only %lld of %lld z-planes were given", w->path,
             (long long)w->lv[0].z_in, (long long)w->info.dims[2]);
    return fail(w, RF_ETRUNC, errbuf, errlen);
  }
  if ((st = flush_levels(w)) != RF_OK) return fail(w, st, errbuf, errlen);
  if ((st = commit(w)) != RF_OK) return fail(w, st, errbuf, errlen);
  w->finished = 1;
  return RF_OK;
}

void rf_store_writer_close(rf_store_writer **wp) {
  rf_store_writer *w = wp ? *wp : NULL;
  if (!w) return;
  if (w->fd >= 0) w->io.close(w->fd);
  if (w->tmp && !w->finished) w->io.unlink(w->tmp);
  rf__tmp_unregister(w->tmp_slot);
  for (int l = 0; l < w->nlevels; l++) {
    wlevel *L = &w->lv[l];
    free_frames(L);
    free(L->frames);
    free(L->ents);
    free(L->layer_crc);
    free(L->buf);
    free(L->pend);
    free(L->in);
  }
  for (int t = 0; w->ctx && t < w->threads; t++) {
    free(w->ctx[t].f);
    free(w->ctx[t].raw);
    free(w->ctx[t].out);
    ZSTD_freeCCtx(w->ctx[t].cctx);
  }
  free(w->ctx);
  free(w->ebuf);
  free(w->tmp);
  free(w->dest);
  free(w->path);
  free(w);
  *wp = NULL;
}
