/* The disk provider: one instance per worker over a shared open store. No
 * cell is home. fetch() (or the float request()) queues a slot and returns;
 * the instance's I/O threads take queued slots in order, pread and check the
 * frame, decompress it straight into the engine's slot (in the volume's own
 * type; request converts to floats), and move the slot to the
 * ready list, which poll() drains and wait() blocks on (mutex + condvar).
 * Slots live in an array indexed by slot number and the two FIFOs are linked
 * through it, so the queue is bounded by the engine's cache of C slots. The
 * only decompressed memory outside the slots is one cell per I/O thread.
 * The engine must not free a slot's buffer while its load is in flight
 * (closing the provider first waits for every load).
 */
#include <fcntl.h>
#include <stdlib.h>
#include <string.h>

#include "disk/rf_disk.h"
#include "store/store_internal.h"

#define MAX_IO_THREADS 64

enum { SLOT_IDLE, SLOT_QUEUED, SLOT_LOADING, SLOT_READY, SLOT_HELD };

typedef struct slot {
  int64_t cell;
  int level; /* 0, or a coarser level of the store (lvs) */
  void *dst;
  int native; /* dst takes the cell in the store's type, not floats */
  int state;
  int next; /* link in the pending or ready FIFO */
} slot;

typedef struct fifo {
  int head, tail;
} fifo;

typedef struct disk_state {
  rf_store *store;
  int nthreads, started, drop_after_read;
  pthread_t tid[MAX_IO_THREADS];
  rf__store_scratch scratch[MAX_IO_THREADS];
  pthread_mutex_t lock;
  pthread_cond_t work, done;
  int lock_ok, work_ok, done_ok, stopping;
  slot *slots;
  int nslots;
  fifo pending, ready;
  int inflight, decoding;
  int64_t held;
  /* Coarser levels of the same file (RF_PROVIDER_CTL_LEVEL), opened on
   * demand, each with its own scratch per I/O thread. */
  rf_store *lvs[RF_SHADOW_LEVEL_MAX + 1];
  rf__store_scratch lscratch[RF_SHADOW_LEVEL_MAX + 1][MAX_IO_THREADS];
  rf_status level_error; /* the last level that could not be served */
  char level_line[512];
  rf_status error;
  int64_t error_cell;
  int error_level;
  char error_line[512];
  rf_provider_counters ctr;
  rf_disk_provider_stats st;
} disk_state;

typedef struct thread_arg {
  disk_state *s;
  int index;
} thread_arg;

void rf_disk_config_default(rf_disk_config *c) {
  memset(c, 0, sizeof *c);
  c->io_threads = 2;
}

static void fifo_push(disk_state *s, fifo *f, int i) {
  s->slots[i].next = -1;
  if (f->tail >= 0) s->slots[f->tail].next = i;
  else f->head = i;
  f->tail = i;
}

static int fifo_pop(disk_state *s, fifo *f) {
  int i = f->head;
  if (i < 0) return -1;
  f->head = s->slots[i].next;
  if (f->head < 0) f->tail = -1;
  return i;
}

/* Take a queued slot (lock held); -1 when stopping. */
static int take_work(disk_state *s) {
  while (!s->stopping && s->pending.head < 0) pthread_cond_wait(&s->work, &s->lock);
  if (s->stopping) return -1;
  int i = fifo_pop(s, &s->pending);
  s->slots[i].state = SLOT_LOADING;
  if (++s->decoding > s->st.peak_decoding) s->st.peak_decoding = s->decoding;
  return i;
}

static void drop_pages(rf_store *d, int64_t cell) {
  const rf__store_entry *e = rf__store_entry_at(d, cell);
  rf__store_io(d)->fadvise(rf__store_fd(d), (off_t)e->offset, (off_t)e->csize,
                           POSIX_FADV_DONTNEED);
}

static rf_store *level_store(const disk_state *s, int level) {
  return level ? s->lvs[level] : s->store;
}

/* The first failed load (lock held): record it and cancel every queued
 * load, so after an error only the loads already running still touch the
 * engine's slots; poll and wait let those finish before reporting. */
static void fail_all(disk_state *s, rf_status st, int64_t cell, int level, const char *line) {
  int i;
  s->error = st;
  s->error_cell = cell;
  s->error_level = level;
  snprintf(s->error_line, sizeof s->error_line, "%s", line);
  rf__store_note_error(s->store, line);
  while ((i = fifo_pop(s, &s->pending)) >= 0) {
    s->slots[i].state = SLOT_IDLE;
    s->inflight--;
    s->held--;
  }
}

static void *io_thread(void *p) {
  thread_arg a = *(thread_arg *)p;
  disk_state *s = a.s;
  char line[512];
  free(p);
  pthread_mutex_lock(&s->lock);
  for (int i; (i = take_work(s)) >= 0;) {
    int64_t cell = s->slots[i].cell;
    void *dst = s->slots[i].dst;
    int native = s->slots[i].native, level = s->slots[i].level;
    rf_store *d = level_store(s, level);
    rf__store_scratch *sc = level ? &s->lscratch[level][a.index] : &s->scratch[a.index];
    uint64_t calls = 0, bytes = 0;
    double io = 0, dec = 0;
    pthread_mutex_unlock(&s->lock);
    rf_status st =
        native ? rf__store_load_cell_native(d, sc, cell, dst, &calls, &bytes, &io, &dec, line,
                                            sizeof line)
               : rf__store_load_cell(d, sc, cell, dst, &calls, &bytes, &io, &dec, line,
                                     sizeof line);
    if (s->drop_after_read) drop_pages(d, cell);
    pthread_mutex_lock(&s->lock);
    s->decoding--;
    s->ctr.read_calls += calls;
    s->ctr.bytes_read += bytes;
    s->st.io_s += io;
    s->st.decode_s += dec;
    if (st == RF_OK) s->ctr.decompressions++;
    else if (s->error == RF_OK) fail_all(s, st, cell, level, line);
    s->inflight--;
    s->slots[i].state = SLOT_READY;
    fifo_push(s, &s->ready, i);
    pthread_cond_broadcast(&s->done);
  }
  pthread_mutex_unlock(&s->lock);
  return NULL;
}

static rf_status start_threads(disk_state *s) {
  for (int t = 0; t < s->nthreads; t++) {
    rf_status st = rf__store_scratch_init(s->store, &s->scratch[t]);
    if (st != RF_OK) return st;
    s->st.scratch_bytes += s->scratch[t].bytes;
  }
  for (int t = 0; t < s->nthreads; t++) {
    thread_arg *a = rf__malloc(sizeof *a);
    if (!a) return RF_ENOMEM;
    *a = (thread_arg){s, t};
    if (pthread_create(&s->tid[t], NULL, io_thread, a) != 0) {
      free(a);
      return RF_ETHREAD;
    }
    s->started = t + 1;
  }
  return RF_OK;
}

static rf_status disk_open(void *state, const void *config) {
  disk_state *s = state;
  const rf_disk_config *c = config;
  s->pending = s->ready = (fifo){-1, -1};
  if (!c || !c->store || c->io_threads < 1 || c->io_threads > MAX_IO_THREADS)
    return RF_EINVAL;
  s->store = c->store;
  s->nthreads = c->io_threads;
  s->drop_after_read = c->drop_after_read;
  s->lock_ok = pthread_mutex_init(&s->lock, NULL) == 0;
  s->work_ok = s->lock_ok && pthread_cond_init(&s->work, NULL) == 0;
  s->done_ok = s->work_ok && pthread_cond_init(&s->done, NULL) == 0;
  if (!s->done_ok) return RF_ETHREAD;
  return start_threads(s);
}

static void disk_close(void *state) {
  disk_state *s = state;
  if (s->lock_ok && s->work_ok) {
    pthread_mutex_lock(&s->lock);
    s->stopping = 1;
    pthread_cond_broadcast(&s->work);
    pthread_mutex_unlock(&s->lock);
  }
  for (int t = 0; t < s->started; t++) pthread_join(s->tid[t], NULL);
  for (int t = 0; t < s->nthreads; t++) rf__store_scratch_free(&s->scratch[t]);
  for (int l = 1; l <= RF_SHADOW_LEVEL_MAX; l++) {
    if (!s->lvs[l]) continue;
    for (int t = 0; t < s->nthreads; t++) rf__store_scratch_free(&s->lscratch[l][t]);
    s->lvs[l] = NULL; /* the store's own */
  }
  if (s->done_ok) pthread_cond_destroy(&s->done);
  if (s->work_ok) pthread_cond_destroy(&s->work);
  if (s->lock_ok) pthread_mutex_destroy(&s->lock);
  free(s->slots);
  s->slots = NULL;
}

static rf_status disk_describe(void *state, rf_grid *grid) {
  disk_state *s = state;
  *grid = *rf_store_grid(s->store);
  return RF_OK;
}

static rf_status disk_cell_ranges(void *state, float *lo, float *hi) {
  disk_state *s = state;
  for (int64_t c = 0; c < rf_store_grid(s->store)->cells_total; c++)
    rf_store_cell_range(s->store, c, &lo[c], &hi[c]);
  return RF_OK;
}

static int disk_is_home(void *state, int64_t cell) {
  (void)state;
  (void)cell;
  return 0;
}

static rf_status disk_home_cell(void *state, int64_t cell, const float **data) {
  (void)state;
  (void)cell;
  *data = NULL;
  return RF_EINVAL; /* no cell is home here */
}

static rf_status grow_slots(disk_state *s, int want) {
  int n = s->nslots ? s->nslots : 8;
  while (n <= want) n *= 2;
  slot *p = rf__realloc(s->slots, (size_t)n * sizeof *p);
  if (!p) return RF_ENOMEM;
  for (int i = s->nslots; i < n; i++) p[i] = (slot){.state = SLOT_IDLE, .next = -1};
  s->slots = p;
  s->nslots = n;
  return RF_OK;
}

static rf_status queue_slot(disk_state *s, int64_t cell, int level, int i, void *dst,
                            int native) {
  rf_status st = i >= s->nslots ? grow_slots(s, i) : RF_OK;
  if (st != RF_OK) return st;
  slot *x = &s->slots[i];
  if (x->state == SLOT_QUEUED || x->state == SLOT_LOADING || x->state == SLOT_READY)
    return RF_EPROVIDER; /* the engine reused a slot still in flight */
  if (x->state == SLOT_HELD) s->held--; /* re-request implies release */
  x->cell = cell;
  x->level = level;
  x->dst = dst;
  x->native = native;
  x->state = SLOT_QUEUED;
  fifo_push(s, &s->pending, i);
  s->inflight++;
  if (++s->held > s->st.peak_slots) s->st.peak_slots = s->held;
  pthread_cond_signal(&s->work);
  return RF_OK;
}

static rf_status disk_request(void *state, int64_t cell, int slot_id, float *dst) {
  disk_state *s = state;
  rf_status st;
  if (cell < 0 || cell >= rf_store_grid(s->store)->cells_total || slot_id < 0 || !dst)
    return RF_EINVAL;
  pthread_mutex_lock(&s->lock);
  st = s->error != RF_OK ? s->error : queue_slot(s, cell, 0, slot_id, dst, 0);
  pthread_mutex_unlock(&s->lock);
  return st;
}

/* Typed: the frame decoded in place into the engine's buffer. */
static rf_status disk_fetch(void *state, rf_cell_request *req) {
  disk_state *s = state;
  rf_status st;
  if (!req) return RF_EINVAL;
  if (req->channel != RF_CHANNEL_DATA || req->level < 0 || req->level > RF_SHADOW_LEVEL_MAX ||
      !level_store(s, req->level))
    return RF_ENOTSUP;
  const rf_grid *g = rf_store_grid(level_store(s, req->level));
  if (req->cell < 0 || req->cell >= g->cells_total || req->slot < 0 || !req->buf)
    return RF_EINVAL;
  if (req->buf_bytes < rf__store_raw_bytes(s->store)) return RF_EINVAL;
  memset(&req->ref, 0, sizeof req->ref);
  req->ref.data = req->buf;
  req->ref.dtype = rf__store_dtype(s->store);
  req->ref.row_stride = g->cell_dim;
  req->ref.plane_stride = (int64_t)g->cell_dim * g->cell_dim;
  pthread_mutex_lock(&s->lock);
  st = s->error != RF_OK ? s->error : queue_slot(s, req->cell, req->level, req->slot, req->buf, 1);
  pthread_mutex_unlock(&s->lock);
  return st;
}

static rf_status disk_home_ref(void *state, int64_t cell, int channel, rf_cell_ref *out) {
  (void)state;
  (void)cell;
  (void)channel;
  memset(out, 0, sizeof *out);
  return RF_EINVAL; /* no cell is home here */
}

/* Move up to max ready slots out (lock held). After an error, first let
 * the running loads finish: the engine may free its slots once told. */
static rf_status drain(disk_state *s, int *slots, int max, int *n) {
  int k = 0, i;
  while (s->error != RF_OK && s->decoding > 0) pthread_cond_wait(&s->done, &s->lock);
  while (k < max && (i = fifo_pop(s, &s->ready)) >= 0) {
    s->slots[i].state = SLOT_HELD;
    slots[k++] = i;
  }
  *n = k;
  return s->error;
}

static rf_status disk_poll(void *state, int *slots, int max, int *n) {
  disk_state *s = state;
  pthread_mutex_lock(&s->lock);
  rf_status st = drain(s, slots, max, n);
  pthread_mutex_unlock(&s->lock);
  return st;
}

static rf_status disk_wait(void *state, int *slots, int max, int *n) {
  disk_state *s = state;
  rf_status st;
  *n = 0;
  if (max < 1) return RF_EINVAL;
  pthread_mutex_lock(&s->lock);
  while (s->ready.head < 0 && s->inflight > 0 && s->error == RF_OK)
    pthread_cond_wait(&s->done, &s->lock);
  if (s->ready.head < 0 && s->error == RF_OK) st = RF_EPROVIDER; /* nothing in flight */
  else st = drain(s, slots, max, n);
  pthread_mutex_unlock(&s->lock);
  return st;
}

static void disk_release(void *state, int slot_id) {
  disk_state *s = state;
  pthread_mutex_lock(&s->lock);
  if (slot_id >= 0 && slot_id < s->nslots && s->slots[slot_id].state == SLOT_HELD) {
    s->slots[slot_id].state = SLOT_IDLE;
    s->held--;
  }
  pthread_mutex_unlock(&s->lock);
}

static rf_status disk_counters(void *state, rf_provider_counters *out) {
  disk_state *s = state;
  pthread_mutex_lock(&s->lock);
  *out = s->ctr;
  out->extra_bytes = s->st.scratch_bytes + (uint64_t)s->nslots * sizeof(slot);
  pthread_mutex_unlock(&s->lock);
  return RF_OK;
}

static rf_status disk_stats(disk_state *s, rf_disk_provider_stats *out) {
  if (!out) return RF_EINVAL;
  pthread_mutex_lock(&s->lock);
  *out = s->st;
  pthread_mutex_unlock(&s->lock);
  return RF_OK;
}

/* The line names the store, the cell and the file offset (cellio.c). */
static rf_status disk_last_error(void *state, rf_provider_error *out) {
  disk_state *s = state;
  pthread_mutex_lock(&s->lock);
  out->status = s->error;
  out->cell = s->error == RF_OK ? -1 : s->error_cell;
  out->offset = -1;
  if (s->error != RF_OK) {
    const rf__store_entry *e = rf__store_entry_at(level_store(s, s->error_level), s->error_cell);
    if (e) out->offset = (int64_t)e->offset;
    snprintf(out->message, sizeof out->message, "%s", s->error_line);
  } else if (s->level_error != RF_OK) {
    out->status = s->level_error;
    snprintf(out->message, sizeof out->message, "%s", s->level_line);
  }
  pthread_mutex_unlock(&s->lock);
  return RF_OK;
}

/* A coarser level of the store, L levels below the one this provider
 * serves, with its I/O threads' scratch (RF_PROVIDER_CTL_LEVEL). */
static rf_status open_level(disk_state *s, const rf_provider_level *q) {
  rf_store_info in;
  rf_store_get_info(s->store, &in);
  const int L = q->level, want = in.level + L;
  const char *path = rf__store_path(s->store);
  rf_status st = RF_OK;
  if (want >= in.levels) {
    snprintf(s->level_line, sizeof s->level_line,
             "%s: the light at level %d needs store level %d, but the store has %d level%s "
             "(build it with rf-brick build --levels=auto)",
             path, L, want, in.levels, in.levels == 1 ? "" : "s");
    return RF_ERANGE;
  }
  rf_store *d = NULL; /* one open of the level, shared by every worker's provider */
  st = rf__store_sibling(s->store, want, &d, s->level_line, sizeof s->level_line);
  if (st != RF_OK) return st;
  const rf_grid *g = rf_store_grid(d);
  for (int a = 0; a < 3; a++)
    if (g->dims[a] != q->grid.dims[a]) st = RF_EINVAL;
  if (g->cell != q->grid.cell || g->cells_total != q->grid.cells_total) st = RF_EINVAL;
  if (st != RF_OK)
    snprintf(s->level_line, sizeof s->level_line,
             "%s: store level %d is %lld x %lld x %lld voxels in cells of %d, not the light "
             "level's %lld x %lld x %lld in cells of %d",
             path, want, (long long)g->dims[0], (long long)g->dims[1], (long long)g->dims[2],
             g->cell, (long long)q->grid.dims[0], (long long)q->grid.dims[1],
             (long long)q->grid.dims[2], q->grid.cell);
  uint64_t scratch = 0;
  for (int t = 0; st == RF_OK && t < s->nthreads; t++) {
    st = rf__store_scratch_init(d, &s->lscratch[L][t]);
    if (st == RF_OK) scratch += s->lscratch[L][t].bytes;
    else snprintf(s->level_line, sizeof s->level_line, "%s: out of memory", path);
  }
  if (st != RF_OK) {
    for (int t = 0; t < s->nthreads; t++) rf__store_scratch_free(&s->lscratch[L][t]);
    return st;
  }
  pthread_mutex_lock(&s->lock);
  s->lvs[L] = d;
  s->st.scratch_bytes += scratch;
  pthread_mutex_unlock(&s->lock);
  return RF_OK;
}

static rf_status disk_level(disk_state *s, rf_provider_level *q) {
  if (!q || q->level < 1) return RF_EINVAL;
  if (q->level > RF_SHADOW_LEVEL_MAX) return RF_ERANGE;
  rf_status st = s->lvs[q->level] ? RF_OK : open_level(s, q);
  s->level_error = st;
  if (st != RF_OK) return st;
  s->level_line[0] = '\0';
  if (q->lo && q->hi) { /* from the level's index, no cell read */
    rf_store *d = s->lvs[q->level];
    for (int64_t c = 0; c < rf_store_grid(d)->cells_total; c++)
      rf_store_cell_range(d, c, &q->lo[c], &q->hi[c]);
    q->ranges = 1;
  }
  return RF_OK;
}

static rf_status disk_control(void *state, int op, void *arg) {
  disk_state *s = state;
  switch (op) {
  case RF_PROVIDER_CTL_DROP_PAGE_CACHE: return rf_store_drop_cache(s->store);
  case RF_PROVIDER_CTL_IO_THREADS:
    if (!arg) return RF_EINVAL;
    *(int *)arg = s->nthreads;
    return RF_OK;
  case RF_PROVIDER_CTL_BACKEND_STATS: return disk_stats(s, arg);
  case RF_PROVIDER_CTL_LEVEL: return disk_level(s, arg);
  default: return RF_ENOTSUP;
  }
}

/* Another render on the instance: its counters and figures start at zero. */
static rf_status disk_restart(void *state) {
  disk_state *s = state;
  pthread_mutex_lock(&s->lock);
  memset(&s->ctr, 0, sizeof s->ctr);
  s->st.peak_slots = s->st.peak_decoding = 0;
  s->st.io_s = s->st.decode_s = 0;
  pthread_mutex_unlock(&s->lock);
  return RF_OK;
}

static rf_status disk_cell_type(void *state, rf_dtype *out) {
  *out = rf__store_dtype(((disk_state *)state)->store);
  return RF_OK;
}

/* The store's identity (rf_store_identity: header and index CRC-32s). */
static rf_status disk_identity(void *state, uint8_t digest[32]) {
  rf_store_identity(((disk_state *)state)->store, digest);
  return RF_OK;
}

const rf_provider_methods rf_disk_methods = {
    .version = 2,
    .name = "disk",
    .state_size = sizeof(disk_state),
    .open = disk_open,
    .close = disk_close,
    .describe = disk_describe,
    .cell_ranges = disk_cell_ranges,
    .is_home = disk_is_home,
    .home_cell = disk_home_cell,
    .request = disk_request,
    .poll = disk_poll,
    .wait = disk_wait,
    .release = disk_release,
    .finish = NULL,
    .counters = disk_counters,
    .last_error = disk_last_error,
    .control = disk_control,
    .restart = disk_restart,
    .identity = disk_identity,
    .cell_type = disk_cell_type,
    .home_ref = disk_home_ref,
    .fetch = disk_fetch,
};
