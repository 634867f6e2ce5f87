/* The in-process shared-memory provider. The volume lives once, in its own
 * type, in one array padded by its border voxels (rf__padded), so every cell
 * is a view into it, ghosts included, and nothing is copied into cells
 * (docs/design.md, "Cells in their own type"). Homes are dealt as for every
 * back-end; a worker's home cells are used in place, and a fetch of any other
 * cell hands over the view at once (zero copy), still counted as a fetch, so
 * the counters keep their meaning. This is the reference back-end: the MPI
 * provider reproduces its counts exactly. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include <pthread.h>

#include "shm/rf_shm.h"
#include "rf_internal.h"
#include "store/store_internal.h"

struct rf_shm {
  rf_grid grid;
  int workers;
  rf__padded vol; /* the volume, padded: every cell a view */
  /* Coarser levels (RF_PROVIDER_CTL_LEVEL), made on first demand under
   * lvlock and kept: lv[l] for 1 <= l <= nlv, each padded as vol is. */
  pthread_mutex_t lvlock;
  int lvlock_ok, nlv;
  rf_grid lvg[RF_SHADOW_LEVEL_MAX + 1];
  rf__padded lv[RF_SHADOW_LEVEL_MAX + 1];
  float *lvlo[RF_SHADOW_LEVEL_MAX + 1], *lvhi[RF_SHADOW_LEVEL_MAX + 1];
  /* Or, where the volume came from a brick store that has the level (level
   * store_level + l of store_path) in shm's cells: that level, open, its
   * cells read when fetched (stg, stlo, sthi its grid and ranges). */
  char *store_path;
  int store_level;
  uint8_t st_tried[RF_SHADOW_LEVEL_MAX + 1];
  rf_store *st[RF_SHADOW_LEVEL_MAX + 1];
  rf_grid stg[RF_SHADOW_LEVEL_MAX + 1];
  float *stlo[RF_SHADOW_LEVEL_MAX + 1], *sthi[RF_SHADOW_LEVEL_MAX + 1];
  float *lo, *hi; /* per-cell value range, ghosts included */
  int32_t *home;
  double vlo, vhi; /* the volume's value range */
};

/* Running range of n voxels of type t (NaNs ignored). */
static void span_minmax(rf_dtype t, const void *p, size_t n, double *mn, double *mx) {
  float a, b; /* every value of these types is a float, exactly */
  if (!rf__values_range(t, p, n, &a, &b)) return;
  if (a < *mn) *mn = a;
  if (b > *mx) *mx = b;
}

/* Grid, padded array and tables for a volume of info; the caller fills the
 * array (rf__padded_put) and calls shm_finish. */
static rf_status shm_alloc(rf_shm **out, const rf_volume_info *info, int cell, int workers) {
  rf_shm *m = rf__calloc(1, sizeof *m);
  *out = m;
  if (!m) return RF_ENOMEM;
  m->workers = workers;
  m->lvlock_ok = pthread_mutex_init(&m->lvlock, NULL) == 0;
  if (!m->lvlock_ok) return RF_ETHREAD;
  m->vlo = INFINITY;
  m->vhi = -INFINITY;
  rf_status s = rf_grid_init(&m->grid, info, cell);
  if (s == RF_OK) s = rf__padded_init(&m->vol, &m->grid, info->dtype);
  if (s != RF_OK) return s;
  size_t n = (size_t)m->grid.cells_total;
  m->lo = rf__malloc(n * sizeof(float));
  m->hi = rf__malloc(n * sizeof(float));
  m->home = rf__malloc(n * sizeof(int32_t));
  return m->lo && m->hi && m->home ? RF_OK : RF_ENOMEM;
}

static rf_status shm_finish(rf_shm *m, uint64_t seed) {
  rf__padded_finish(&m->vol, &m->grid);
  if (m->vlo > m->vhi) m->vlo = m->vhi = 0.0; /* empty or all NaN */
  for (int64_t c = 0; c < m->grid.cells_total; c++) {
    rf_cell_ref r = rf__padded_cell(&m->vol, &m->grid, c);
    rf__cell_minmax(&r, m->grid.cell_dim, &m->lo[c], &m->hi[c]);
  }
  return rf_home_assign(m->grid.cells_total, m->workers, seed, m->home);
}

rf_status rf_shm_create(rf_shm **out, const rf_volume *vol, int cell, int workers,
                        uint64_t seed) {
  if (!out) return RF_EINVAL;
  *out = NULL;
  if (!vol || workers < 1) return RF_EINVAL;
  rf_shm *m = NULL;
  const rf_volume_info *info = rf_volume_get_info(vol);
  rf_status s = shm_alloc(&m, info, cell, workers);
  if (s == RF_OK) {
    size_t n = (size_t)info->dims[0] * (size_t)info->dims[1] * (size_t)info->dims[2];
    rf__padded_put(&m->vol, &m->grid, rf_volume_cdata(vol), 0, info->dims[2]);
    span_minmax(info->dtype, rf_volume_cdata(vol), n, &m->vlo, &m->vhi);
    s = shm_finish(m, seed);
  }
  if (s != RF_OK) {
    rf_shm_close(&m);
    return s;
  }
  *out = m;
  return RF_OK;
}

rf_status rf_shm_create_slabs(rf_shm **out, rf_volume_slabs *in, int cell, int workers,
                              uint64_t seed, char *errbuf, size_t errlen) {
  if (!out) return RF_EINVAL;
  *out = NULL;
  if (!in || workers < 1) return RF_EINVAL;
  rf_shm *m = NULL;
  const rf_volume_info *info = rf_volume_slabs_info(in);
  rf_status s = shm_alloc(&m, info, cell, workers);
  if (s != RF_OK) {
    rf_shm_close(&m);
    return rf__errf(errbuf, errlen, s, "cannot hold the volume in cells of %d voxels: %s", cell,
                    rf_strerror(s));
  }
  /* Planes a few MiB at a time, straight into the padded array. */
  const size_t plane = (size_t)info->dims[0] * (size_t)info->dims[1] * rf_dtype_size(info->dtype);
  int64_t step = (int64_t)((4u << 20) / (plane ? plane : 1));
  if (step < 1) step = 1;
  if (step > info->dims[2]) step = info->dims[2];
  void *buf = rf__malloc(plane * (size_t)step);
  if (!buf) s = rf__errf(errbuf, errlen, RF_ENOMEM, "out of memory for %lld planes", (long long)step);
  for (int64_t z = 0; s == RF_OK && z < info->dims[2]; z += step) {
    int64_t nz = info->dims[2] - z < step ? info->dims[2] - z : step;
    s = rf_volume_slabs_read(in, nz, buf, errbuf, errlen);
    if (s != RF_OK) break;
    rf__padded_put(&m->vol, &m->grid, buf, z, nz);
    span_minmax(info->dtype, buf, plane / rf_dtype_size(info->dtype) * (size_t)nz, &m->vlo,
                &m->vhi);
  }
  free(buf);
  if (s == RF_OK) s = shm_finish(m, seed);
  if (s != RF_OK) {
    rf_shm_close(&m);
    return s;
  }
  *out = m;
  return RF_OK;
}

void rf_shm_close(rf_shm **mp) {
  if (!mp || !*mp) return;
  rf_shm *m = *mp;
  rf__padded_free(&m->vol);
  for (int l = 1; l <= m->nlv; l++) {
    rf__padded_free(&m->lv[l]);
    free(m->lvlo[l]);
    free(m->lvhi[l]);
  }
  for (int l = 1; l <= RF_SHADOW_LEVEL_MAX; l++) {
    rf_store_close(&m->st[l]);
    free(m->stlo[l]);
    free(m->sthi[l]);
  }
  free(m->store_path);
  if (m->lvlock_ok) pthread_mutex_destroy(&m->lvlock);
  free(m->lo);
  free(m->hi);
  free(m->home);
  free(m);
  *mp = NULL;
}

const rf_grid *rf_shm_grid(const rf_shm *m) { return &m->grid; }

void rf_shm_value_range(const rf_shm *m, double *lo, double *hi) {
  *lo = m->vlo;
  *hi = m->vhi;
}

size_t rf_shm_bytes(const rf_shm *m) { return m->vol.bytes; }

/* ---- coarser levels ---- */

enum { RF__SHM_LEVEL_THREADS = 16 }; /* at most, building a level */

typedef struct level_io {
  const rf__padded *src;
  const rf_grid *sg;
  rf__padded *dst;
  const rf_grid *dg;
} level_io;

static void level_get(void *u, int64_t z, void *buf) {
  level_io *q = u;
  rf__padded_get(q->src, q->sg, z, buf);
}

static void level_put(void *u, int64_t z, const void *plane) {
  level_io *q = u;
  rf__padded_put(q->dst, q->dg, plane, z, 1);
}

/* One thread's share of a level: output planes [z0, z1) from input planes
 * [2 z0, 2 z1) (clamped at the volume's end, where the filter clamps), then
 * the value ranges of cells [c0, c1). The filter makes each output plane
 * from its two input planes alone, so the shares give the whole level's
 * bits. */
typedef struct level_job {
  level_io q;
  rf_dtype t;
  int64_t z0, z1, c0, c1;
  float *lo, *hi;
  rf_status st;
} level_job;

static void job_get(void *u, int64_t z, void *buf) {
  level_job *j = u;
  level_get(&j->q, z + 2 * j->z0, buf);
}

static void job_put(void *u, int64_t z, const void *plane) {
  level_job *j = u;
  level_put(&j->q, z + j->z0, plane);
}

static void *job_planes(void *u) {
  level_job *j = u;
  const int64_t *d = j->q.sg->dims, top = 2 * j->z1 < d[2] ? 2 * j->z1 : d[2];
  const int64_t sub[3] = {d[0], d[1], top - 2 * j->z0};
  j->st = sub[2] > 0 ? rf__level_planes(j->t, sub, job_get, job_put, j) : RF_OK;
  return NULL;
}

static void *job_ranges(void *u) {
  level_job *j = u;
  for (int64_t c = j->c0; c < j->c1; c++) {
    rf_cell_ref r = rf__padded_cell(j->q.dst, j->q.dg, c);
    rf__cell_minmax(&r, j->q.dg->cell_dim, &j->lo[c], &j->hi[c]);
  }
  return NULL;
}

/* fn over the n jobs: n - 1 threads and this one (a thread that cannot be
 * started runs its job here). */
static void run_jobs(level_job *jobs, int n, void *(*fn)(void *)) {
  pthread_t tid[RF__SHM_LEVEL_THREADS];
  int started[RF__SHM_LEVEL_THREADS] = {0};
  for (int i = 1; i < n; i++) started[i] = pthread_create(&tid[i], NULL, fn, &jobs[i]) == 0;
  fn(&jobs[0]);
  for (int i = 1; i < n; i++) {
    if (started[i]) pthread_join(tid[i], NULL);
    else fn(&jobs[i]);
  }
}

rf_status rf__shm_level_store(rf_shm *m, const char *path, int level) {
  free(m->store_path);
  m->store_path = path ? strdup(path) : NULL;
  m->store_level = level;
  return !path || m->store_path ? RF_OK : RF_ENOMEM;
}

/* Level L from the store the volume came from (under lvlock): 1 if it is
 * there, in shm's cells and type, and open now; tried once per level. */
static int open_store_level(rf_shm *m, int L) {
  if (m->st[L]) return 1;
  if (!m->store_path || m->st_tried[L]) return 0;
  m->st_tried[L] = 1;
  rf_store *d = NULL;
  rf_grid want;
  rf_store_info in;
  rf_store_open_settings os;
  rf_store_open_settings_default(&os);
  os.index_slice = 1; /* the volume's load checked the whole index */
  if (rf__level_grid(&m->grid, L, &want) != RF_OK ||
      rf_store_open_level(&d, m->store_path, m->store_level + L, &os, NULL, 0) != RF_OK)
    return 0;
  rf_store_get_info(d, &in);
  const rf_grid *g = rf_store_grid(d);
  int same = in.volume.dtype == m->vol.dtype && g->cell == want.cell && g->ghost == want.ghost;
  for (int a = 0; a < 3; a++) same = same && g->dims[a] == want.dims[a];
  const size_t n = (size_t)g->cells_total;
  float *lo = same ? rf__malloc(n * sizeof *lo) : NULL, *hi = same ? rf__malloc(n * sizeof *hi) : NULL;
  if (!lo || !hi) {
    free(lo);
    free(hi);
    rf_store_close(&d);
    return 0;
  }
  for (size_t c = 0; c < n; c++) rf_store_cell_range(d, (int64_t)c, &lo[c], &hi[c]);
  m->stg[L] = *g;
  m->stlo[L] = lo;
  m->sthi[L] = hi;
  m->st[L] = d;
  return 1;
}

/* Levels 1..L, each from the one before by the store's filter. */
static rf_status shm_levels(rf_shm *m, int L) {
  rf_status st = RF_OK;
  pthread_mutex_lock(&m->lvlock);
  while (st == RF_OK && m->nlv < L) {
    const int l = m->nlv + 1;
    st = rf__level_grid(&m->grid, l, &m->lvg[l]);
    if (st == RF_OK) st = rf__padded_init(&m->lv[l], &m->lvg[l], m->vol.dtype);
    const size_t n = (size_t)m->lvg[l].cells_total;
    m->lvlo[l] = st == RF_OK ? rf__malloc(n * sizeof(float)) : NULL;
    m->lvhi[l] = st == RF_OK ? rf__malloc(n * sizeof(float)) : NULL;
    if (st == RF_OK && (!m->lvlo[l] || !m->lvhi[l])) st = RF_ENOMEM;
    /* split between as many threads as the workers (who wait for it) */
    level_job jobs[RF__SHM_LEVEL_THREADS];
    const int64_t nz = st == RF_OK ? m->lvg[l].dims[2] : 0;
    int T = m->workers < RF__SHM_LEVEL_THREADS ? m->workers : RF__SHM_LEVEL_THREADS;
    if (T > nz) T = nz > 0 ? (int)nz : 1;
    for (int i = 0; st == RF_OK && i < T; i++) {
      level_job *j = &jobs[i];
      j->q = (level_io){l == 1 ? &m->vol : &m->lv[l - 1], l == 1 ? &m->grid : &m->lvg[l - 1],
                        &m->lv[l], &m->lvg[l]};
      j->t = m->vol.dtype;
      j->z0 = nz * i / T;
      j->z1 = nz * (i + 1) / T;
      j->c0 = (int64_t)n * i / T;
      j->c1 = (int64_t)n * (i + 1) / T;
      j->lo = m->lvlo[l];
      j->hi = m->lvhi[l];
      j->st = RF_OK;
    }
    if (st == RF_OK) run_jobs(jobs, T, job_planes);
    for (int i = 0; st == RF_OK && i < T; i++)
      if (jobs[i].st != RF_OK) st = jobs[i].st;
    if (st != RF_OK) {
      rf__padded_free(&m->lv[l]);
      free(m->lvlo[l]);
      free(m->lvhi[l]);
      break;
    }
    rf__padded_finish(&m->lv[l], &m->lvg[l]);
    run_jobs(jobs, T, job_ranges);
    m->nlv = l;
  }
  pthread_mutex_unlock(&m->lvlock);
  return st;
}

/* ---- per-worker provider instance ---- */

typedef struct shm_state {
  const rf_shm *m;
  int worker;
  int levels;       /* coarser levels this instance was told are ready */
  int *ready;       /* slots completed, not yet reported */
  int nready, cap;
} shm_state;

static rf_status p_open(void *st, const void *config) {
  shm_state *s = st;
  const rf_shm_config *c = config;
  if (!c || !c->shm || c->worker < 0 || c->worker >= c->shm->workers) return RF_EINVAL;
  s->m = c->shm;
  s->worker = c->worker;
  return RF_OK;
}

static void p_close(void *st) {
  shm_state *s = st;
  free(s->ready);
}

static rf_status p_describe(void *st, rf_grid *g) {
  *g = ((shm_state *)st)->m->grid;
  return RF_OK;
}

static rf_status p_cell_ranges(void *st, float *lo, float *hi) {
  const rf_shm *m = ((shm_state *)st)->m;
  memcpy(lo, m->lo, (size_t)m->grid.cells_total * sizeof *lo);
  memcpy(hi, m->hi, (size_t)m->grid.cells_total * sizeof *hi);
  return RF_OK;
}

static int valid(const shm_state *s, int64_t cell) {
  return cell >= 0 && cell < s->m->grid.cells_total;
}

static int p_is_home(void *st, int64_t cell) {
  shm_state *s = st;
  return valid(s, cell) && s->m->home[cell] == s->worker;
}

static rf_status queue_ready(shm_state *s, int slot) {
  if (s->nready == s->cap) {
    int cap = s->cap ? 2 * s->cap : 16;
    int *r = rf__realloc(s->ready, (size_t)cap * sizeof *r);
    if (!r) return RF_ENOMEM;
    s->ready = r;
    s->cap = cap;
  }
  s->ready[s->nready++] = slot;
  return RF_OK;
}

/* Version 1: a float copy of the cell into dst. */
static rf_status p_request(void *st, int64_t cell, int slot, float *dst) {
  shm_state *s = st;
  if (!valid(s, cell) || !dst) return RF_EINVAL;
  rf_status e = queue_ready(s, slot);
  if (e != RF_OK) return e;
  rf_cell_ref r = rf__padded_cell(&s->m->vol, &s->m->grid, cell);
  rf__cell_to_float(&r, s->m->grid.cell_dim, dst);
  return RF_OK;
}

static rf_status p_poll(void *st, int *slots, int max, int *n) {
  shm_state *s = st;
  int k = s->nready < max ? s->nready : max;
  /* s->ready is NULL until the first request: memcpy of 0 bytes from NULL
   * is still undefined behaviour (UBSan "nonnull-attribute"). */
  if (k > 0) {
    memcpy(slots, s->ready, (size_t)k * sizeof *slots);
    memmove(s->ready, s->ready + k, (size_t)(s->nready - k) * sizeof *slots);
    s->nready -= k;
  }
  *n = k;
  return RF_OK;
}

static rf_status p_wait(void *st, int *slots, int max, int *n) {
  shm_state *s = st;
  if (s->nready == 0) return RF_EPROVIDER; /* nothing in flight: a copy is never late */
  return p_poll(st, slots, max, n);
}

static rf_status p_cell_type(void *st, rf_dtype *out) {
  *out = ((shm_state *)st)->m->vol.dtype;
  return RF_OK;
}

static rf_status p_home_ref(void *st, int64_t cell, int channel, rf_cell_ref *out) {
  shm_state *s = st;
  if (channel != RF_CHANNEL_DATA) return RF_ENOTSUP;
  if (!valid(s, cell) || s->m->home[cell] != s->worker) return RF_EINVAL; /* not home here */
  *out = rf__padded_cell(&s->m->vol, &s->m->grid, cell);
  return RF_OK;
}

/* Zero copy: the view into the shared array (of the level asked for),
 * reported at the next poll. */
static rf_status p_fetch(void *st, rf_cell_request *req) {
  shm_state *s = st;
  if (!req) return RF_EINVAL;
  if (req->channel != RF_CHANNEL_DATA || req->level < 0 || req->level > s->levels)
    return RF_ENOTSUP;
  const int l = req->level;
  rf_store *d = l ? s->m->st[l] : NULL; /* set before this instance heard of level l */
  const rf_grid *g = d ? &s->m->stg[l] : l ? &s->m->lvg[l] : &s->m->grid;
  if (req->cell < 0 || req->cell >= g->cells_total) return RF_EINVAL;
  if (d) { /* read from the store's level into the slot */
    if (!req->buf || req->buf_bytes < g->cell_values * rf_dtype_size(s->m->vol.dtype))
      return RF_EINVAL;
    rf_status e = rf_store_read_cell_native(d, req->cell, req->buf, NULL, 0);
    if (e != RF_OK) return e;
    memset(&req->ref, 0, sizeof req->ref);
    req->ref.data = req->buf;
    req->ref.dtype = s->m->vol.dtype;
    req->ref.row_stride = g->cell_dim;
    req->ref.plane_stride = (int64_t)g->cell_dim * g->cell_dim;
    return queue_ready(s, req->slot);
  }
  rf_status e = queue_ready(s, req->slot);
  if (e != RF_OK) return e;
  req->ref = rf__padded_cell(l ? &s->m->lv[l] : &s->m->vol, g, req->cell);
  return RF_OK;
}

static rf_status p_control(void *st, int op, void *arg) {
  shm_state *s = st;
  if (op == RF_PROVIDER_CTL_IMMEDIATE) { /* a fetch is a view, or a copy made in fetch */
    if (!arg) return RF_EINVAL;
    *(int *)arg = 1;
    return RF_OK;
  }
  if (op != RF_PROVIDER_CTL_LEVEL) return RF_ENOTSUP;
  rf_provider_level *q = arg;
  if (!q || q->level < 1) return RF_EINVAL;
  if (q->level > RF_SHADOW_LEVEL_MAX) return RF_ERANGE;
  rf_shm *m = (rf_shm *)s->m; /* the levels alone change, under their lock */
  pthread_mutex_lock(&m->lvlock);
  const int stored = open_store_level(m, q->level);
  pthread_mutex_unlock(&m->lvlock);
  rf_status e = stored ? RF_OK : shm_levels(m, q->level);
  if (e != RF_OK) return e;
  const rf_grid *g = stored ? &m->stg[q->level] : &m->lvg[q->level];
  for (int a = 0; a < 3; a++)
    if (g->dims[a] != q->grid.dims[a]) return RF_EINVAL;
  if (g->cell != q->grid.cell || g->cells_total != q->grid.cells_total) return RF_EINVAL;
  if (q->lo && q->hi) {
    memcpy(q->lo, stored ? m->stlo[q->level] : m->lvlo[q->level],
           (size_t)g->cells_total * sizeof *q->lo);
    memcpy(q->hi, stored ? m->sthi[q->level] : m->lvhi[q->level],
           (size_t)g->cells_total * sizeof *q->hi);
    q->ranges = 1;
  }
  if (q->level > s->levels) s->levels = q->level;
  return RF_OK;
}

static rf_status p_cancel(void *st, const int *slots, int n) {
  shm_state *s = st;
  for (int i = 0; i < n; i++) /* drop them from the completed queue */
    for (int j = 0; j < s->nready; j++)
      if (s->ready[j] == slots[i]) {
        memmove(s->ready + j, s->ready + j + 1, (size_t)(s->nready - j - 1) * sizeof *s->ready);
        s->nready--;
        j--;
      }
  return RF_OK;
}

static rf_status p_restart(void *st) {
  ((shm_state *)st)->nready = 0;
  return RF_OK;
}

const rf_provider_methods rf_shm_methods = {
    .version = 2,
    .name = "shm",
    .state_size = sizeof(shm_state),
    .open = p_open,
    .close = p_close,
    .describe = p_describe,
    .cell_ranges = p_cell_ranges,
    .is_home = p_is_home,
    .home_cell = NULL, /* cells are views in the volume's type: home_ref */
    .request = p_request,
    .poll = p_poll,
    .wait = p_wait,
    .restart = p_restart,
    .cell_type = p_cell_type,
    .home_ref = p_home_ref,
    .fetch = p_fetch,
    .cancel = p_cancel,
    .control = p_control,
};
