/* The streaming store writer. Planes arrive in z order into a buffer of at
 * most E + 2G planes; as soon as it covers a layer of cells (all cells with
 * the same cz, a contiguous id range) the layer is cut with rf_cell_extract,
 * converted to the native type and compressed by T threads, then written in
 * id order, so frames tile the data region in cell order. Memory: the plane
 * buffer, one layer of compressed frames and T cells of scratch, whatever
 * the volume's depth. The file is a temporary until finish renames it.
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

struct rf_store_writer {
  rf_store_io io;
  char *path, *tmp;
  char *dest;     /* path with symlinks followed: what the rename replaces */
  int in_place;   /* dest is a character device or FIFO: copied there at the end */
  int tmp_slot;   /* in the temporaries' registry (rf_output_remove_temporaries) */
  int fd;
  rf_volume_info info;
  rf_grid grid;
  int level, threads;
  size_t vsize, plane_bytes, rsize, bound;
  uint8_t *buf;                 /* planes [buf_z0, buf_z0 + buf_nz) */
  int64_t buf_z0, buf_nz, cap_planes, z_in;
  int next_layer;
  rf__store_entry *index;
  uint64_t data_offset, data_end;
  wctx *ctx;
  uint8_t **frames;             /* one layer's compressed frames */
  int64_t layer_cells;
  rf_status failed;
  int finished;
  char err[512];
};

/* One layer's compression job, shared by its threads. */
typedef struct layer_job {
  rf_store_writer *w;
  int64_t first;
  atomic_llong next;
  atomic_int status;
} layer_job;

void rf_store_writer_settings_default(rf_store_writer_settings *s) {
  memset(s, 0, sizeof *s);
  s->cell = 16;
  s->level = 3;
  s->threads = 0;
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
  if (s->level < ZSTD_minCLevel() || s->level > ZSTD_maxCLevel())
    return rf__errf(errbuf, errlen, RF_ERANGE, "zstd level %d is outside %d..%d", s->level,
                    ZSTD_minCLevel(), ZSTD_maxCLevel());
  if (s->threads < 0)
    return rf__errf(errbuf, errlen, RF_ERANGE, "thread count %d is negative", s->threads);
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
  w->frames = rf__calloc((size_t)w->layer_cells, sizeof *w->frames);
  w->index = rf__calloc((size_t)w->grid.cells_total, sizeof *w->index);
  if (!w->ctx || !w->frames || !w->index) return RF_ENOMEM;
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

/* Sizes and buffers, once the grid is known. */
static rf_status setup(rf_store_writer *w) {
  size_t xy, fb;
  w->vsize = rf_dtype_size(w->info.dtype);
  w->layer_cells = (int64_t)w->grid.ncells[0] * w->grid.ncells[1];
  if (rf__mul_size((size_t)w->info.dims[0], (size_t)w->info.dims[1], &xy) ||
      rf__mul_size(xy, w->vsize, &w->plane_bytes) ||
      rf__mul_size(w->grid.cell_values, w->vsize, &w->rsize) ||
      rf__mul_size(w->grid.cell_values, sizeof(float), &fb))
    return RF_EOVERFLOW;
  w->bound = ZSTD_compressBound(w->rsize);
  w->cap_planes = w->grid.cell + 2 * w->grid.ghost;
  if (w->cap_planes > w->info.dims[2]) w->cap_planes = w->info.dims[2];
  if (rf__mul_size(w->plane_bytes, (size_t)w->cap_planes, &fb)) return RF_EOVERFLOW;
  w->buf = rf__malloc(fb);
  if (!w->buf) return RF_ENOMEM;
  if (w->threads > w->layer_cells) w->threads = (int)w->layer_cells;
  w->data_offset = RF__STORE_HEADER_SIZE + rf__store_index_bytes((uint64_t)w->grid.cells_total);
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
  w->level = s->level;
  w->threads = default_threads(s->threads);
  rf__store_io_resolve(s->io, &w->io);
  if (!(w->path = strdup(path))) { st = RF_ENOMEM; goto fail; }
  if ((st = rf_grid_init(&w->grid, info, s->cell)) != RF_OK) {
    snprintf(w->err, sizeof w->err, "%s: cannot cut into cells of %d: %s", path, s->cell,
             rf_strerror(st));
    goto fail;
  }
  if ((st = setup(w)) != RF_OK) {
    snprintf(w->err, sizeof w->err, "%s: %s", path, rf_strerror(st));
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

static rf_status compress_cell(rf_store_writer *w, wctx *c, int64_t cell, uint8_t **frame) {
  rf__store_entry *e = &w->index[cell];
  size_t n = w->grid.cell_values, z;
  rf_status st = rf_cell_extract(&w->grid, w->info.dtype, w->buf, w->buf_z0, w->buf_nz, cell,
                                 c->f);
  if (st != RF_OK) return st;
  rf_values_minmax(c->f, n, &e->lo, &e->hi);
  rf__store_to_native(w->info.dtype, c->f, n, c->raw);
  z = ZSTD_compressCCtx(c->cctx, c->out, w->bound, c->raw, w->rsize, w->level);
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
  for (;;) {
    long long i = atomic_fetch_add(&j->next, 1);
    if (i >= w->layer_cells || atomic_load(&j->status) != RF_OK) return;
    rf_status st = compress_cell(w, c, j->first + i, &w->frames[i]);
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
static rf_status compress_layer(rf_store_writer *w, int64_t first) {
  layer_job job = {.w = w, .first = first};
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

static rf_status write_layer(rf_store_writer *w, int64_t first) {
  for (int64_t i = 0; i < w->layer_cells; i++) {
    rf__store_entry *e = &w->index[first + i];
    e->offset = w->data_end;
    if (rf__store_pwrite_full(&w->io, w->fd, w->frames[i], e->csize, e->offset) != 0) {
      snprintf(w->err, sizeof w->err, "%s: cannot write %s at offset %llu: %s", w->path, w->tmp,
               (unsigned long long)e->offset, strerror(errno));
      return RF_EWRITE;
    }
    w->data_end += e->csize;
    free(w->frames[i]);
    w->frames[i] = NULL;
  }
  return RF_OK;
}

static void free_frames(rf_store_writer *w) {
  for (int64_t i = 0; w->frames && i < w->layer_cells; i++) {
    free(w->frames[i]);
    w->frames[i] = NULL;
  }
}

/* Emit layer cz, then drop the planes no later layer needs. */
static rf_status emit_layer(rf_store_writer *w, int cz) {
  int64_t first = (int64_t)cz * w->layer_cells, zlo, zhi, keep;
  rf_status st = compress_layer(w, first);
  if (st != RF_OK) {
    snprintf(w->err, sizeof w->err, "%s: compressing cell layer %d: %s", w->path, cz,
             rf_strerror(st));
    free_frames(w);
    return st;
  }
  if ((st = write_layer(w, first)) != RF_OK) {
    free_frames(w);
    return st;
  }
  w->next_layer = cz + 1;
  if (w->next_layer >= w->grid.ncells[2]) return RF_OK;
  rf_cell_z_range(&w->grid, first + w->layer_cells, &zlo, &zhi);
  keep = w->buf_z0 + w->buf_nz - zlo;
  if (keep > 0)
    memmove(w->buf, w->buf + (size_t)(zlo - w->buf_z0) * w->plane_bytes,
            (size_t)keep * w->plane_bytes);
  w->buf_z0 = zlo;
  w->buf_nz = keep > 0 ? keep : 0;
  return RF_OK;
}

static int layer_ready(const rf_store_writer *w) {
  int64_t zlo, zhi;
  if (w->next_layer >= w->grid.ncells[2]) return 0;
  rf_cell_z_range(&w->grid, (int64_t)w->next_layer * w->layer_cells, &zlo, &zhi);
  return w->buf_z0 + w->buf_nz >= zhi;
}

rf_status rf_store_writer_put(rf_store_writer *w, const void *planes, int64_t nz, char *errbuf,
                             size_t errlen) {
  const uint8_t *p = planes;
  if (!w || (!planes && nz > 0) || nz < 0)
    return rf__errf(errbuf, errlen, RF_EINVAL, "bad writer arguments");
  if (w->failed != RF_OK) return fail(w, w->failed, errbuf, errlen);
  if (w->finished || nz > w->info.dims[2] - w->z_in) {
    snprintf(w->err, sizeof w->err, "%s: %lld planes given past the volume's %lld", w->path,
             (long long)(w->z_in + nz - w->info.dims[2]), (long long)w->info.dims[2]);
    return fail(w, RF_ERANGE, errbuf, errlen);
  }
  while (nz > 0) {
    int64_t take = w->cap_planes - w->buf_nz;
    if (take > nz) take = nz;
    memcpy(w->buf + (size_t)w->buf_nz * w->plane_bytes, p, (size_t)take * w->plane_bytes);
    w->buf_nz += take;
    w->z_in += take;
    p += (size_t)take * w->plane_bytes;
    nz -= take;
    while (layer_ready(w)) {
      rf_status st = emit_layer(w, w->next_layer);
      if (st != RF_OK) return fail(w, st, errbuf, errlen);
    }
  }
  return RF_OK;
}

static rf_status write_index(rf_store_writer *w) {
  uint64_t n = (uint64_t)w->grid.cells_total;
  size_t bytes = (size_t)rf__store_index_bytes(n);
  uint8_t *b = rf__malloc(bytes);
  int bad;
  if (!b) return RF_ENOMEM;
  for (uint64_t c = 0; c < n; c++)
    rf__store_entry_encode(&w->index[c], b + c * RF__STORE_ENTRY_SIZE);
  uint32_t crc = rf__store_crc(b, bytes - 4);
  for (int i = 0; i < 4; i++) b[bytes - 4 + (size_t)i] = (uint8_t)(crc >> (8 * i));
  bad = rf__store_pwrite_full(&w->io, w->fd, b, bytes, RF__STORE_HEADER_SIZE);
  free(b);
  return bad ? RF_EWRITE : RF_OK;
}

static rf_status write_header(rf_store_writer *w) {
  rf__store_header h = {0};
  uint8_t b[RF__STORE_HEADER_SIZE];
  h.version = RF_STORE_FORMAT_VERSION;
  h.header_size = RF__STORE_HEADER_SIZE;
  h.dtype = (uint32_t)w->info.dtype;
  h.cell = (uint32_t)w->grid.cell;
  h.ghost = (uint32_t)w->grid.ghost;
  h.compression = RF__STORE_ZSTD;
  h.level = w->level;
  for (int a = 0; a < 3; a++) {
    h.ncells[a] = (uint32_t)w->grid.ncells[a];
    h.dims[a] = w->info.dims[a];
    h.spacing[a] = w->info.spacing[a];
  }
  h.cells_total = (uint64_t)w->grid.cells_total;
  h.index_offset = RF__STORE_HEADER_SIZE;
  h.file_size = w->data_end;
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
  if (w->z_in != w->info.dims[2]) {
    snprintf(w->err, sizeof w->err, "%s: only %lld of %lld z-planes were given", w->path,
             (long long)w->z_in, (long long)w->info.dims[2]);
    return fail(w, RF_ETRUNC, errbuf, errlen);
  }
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
  free_frames(w);
  for (int t = 0; w->ctx && t < w->threads; t++) {
    free(w->ctx[t].f);
    free(w->ctx[t].raw);
    free(w->ctx[t].out);
    ZSTD_freeCCtx(w->ctx[t].cctx);
  }
  free(w->ctx);
  free(w->frames);
  free(w->index);
  free(w->buf);
  free(w->tmp);
  free(w->dest);
  free(w->path);
  free(w);
  *wp = NULL;
}
