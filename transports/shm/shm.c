/* The in-process shared-memory provider. rf_shm_create cuts a resident
 * volume into stored cells once (with ghosts) and deals homes; each worker's
 * provider instance serves its home cells in place and copies any other cell
 * into the engine's slot on request, reporting it at the next poll. This is
 * the reference back-end: the MPI provider reproduces its counts exactly. */
#include <stdlib.h>
#include <string.h>

#include "shm/rf_shm.h"
#include "rf_internal.h"

struct rf_shm {
  rf_grid grid;
  int workers;
  float *cells;   /* cells_total * cell_values */
  float *lo, *hi; /* per-cell value range, ghosts included */
  int32_t *home;
};

rf_status rf_shm_create(rf_shm **out, const rf_volume *vol, int cell, int workers,
                        uint64_t seed) {
  if (!out) return RF_EINVAL;
  *out = NULL;
  if (!vol || workers < 1) return RF_EINVAL;
  rf_shm *m = rf__calloc(1, sizeof *m);
  if (!m) return RF_ENOMEM;
  const rf_volume_info *info = rf_volume_get_info(vol);
  rf_status s = rf_grid_init(&m->grid, info, cell);
  size_t n = 0, cv = m->grid.cell_values;
  if (s == RF_OK && rf__mul_size((size_t)m->grid.cells_total, cv, &n) != 0) s = RF_EOVERFLOW;
  if (s == RF_OK && n > SIZE_MAX / sizeof(float)) s = RF_EOVERFLOW;
  if (s != RF_OK) goto fail;
  m->workers = workers;
  m->cells = rf__malloc(n * sizeof(float));
  m->lo = rf__malloc((size_t)m->grid.cells_total * sizeof(float));
  m->hi = rf__malloc((size_t)m->grid.cells_total * sizeof(float));
  m->home = rf__malloc((size_t)m->grid.cells_total * sizeof(int32_t));
  if (!m->cells || !m->lo || !m->hi || !m->home) {
    s = RF_ENOMEM;
    goto fail;
  }
  for (int64_t c = 0; s == RF_OK && c < m->grid.cells_total; c++) {
    float *dst = m->cells + (size_t)c * cv;
    s = rf_cell_extract(&m->grid, info->dtype, rf_volume_cdata(vol), 0, info->dims[2], c, dst);
    rf_values_minmax(dst, cv, &m->lo[c], &m->hi[c]);
  }
  if (s == RF_OK) s = rf_home_assign(m->grid.cells_total, workers, seed, m->home);
  if (s != RF_OK) goto fail;
  *out = m;
  return RF_OK;
fail:
  rf_shm_close(&m);
  return s;
}

void rf_shm_close(rf_shm **mp) {
  if (!mp || !*mp) return;
  rf_shm *m = *mp;
  free(m->cells);
  free(m->lo);
  free(m->hi);
  free(m->home);
  free(m);
  *mp = NULL;
}

const rf_grid *rf_shm_grid(const rf_shm *m) { return &m->grid; }

/* ---- per-worker provider instance ---- */

typedef struct shm_state {
  const rf_shm *m;
  int worker;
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

static int p_is_home(void *st, int64_t cell) {
  shm_state *s = st;
  return s->m->home[cell] == s->worker;
}

static rf_status p_home_cell(void *st, int64_t cell, const float **data) {
  shm_state *s = st;
  if (cell < 0 || cell >= s->m->grid.cells_total || s->m->home[cell] != s->worker)
    return RF_EPROVIDER;
  *data = s->m->cells + (size_t)cell * s->m->grid.cell_values;
  return RF_OK;
}

static rf_status p_request(void *st, int64_t cell, int slot, float *dst) {
  shm_state *s = st;
  if (cell < 0 || cell >= s->m->grid.cells_total || !dst) return RF_EINVAL;
  if (s->nready == s->cap) {
    int cap = s->cap ? 2 * s->cap : 16;
    int *r = rf__realloc(s->ready, (size_t)cap * sizeof *r);
    if (!r) return RF_ENOMEM;
    s->ready = r;
    s->cap = cap;
  }
  size_t cv = s->m->grid.cell_values;
  memcpy(dst, s->m->cells + (size_t)cell * cv, cv * sizeof *dst);
  s->ready[s->nready++] = slot;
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

const rf_provider_methods rf_shm_methods = {
    .version = 1,
    .name = "shm",
    .state_size = sizeof(shm_state),
    .open = p_open,
    .close = p_close,
    .describe = p_describe,
    .cell_ranges = p_cell_ranges,
    .is_home = p_is_home,
    .home_cell = p_home_cell,
    .request = p_request,
    .poll = p_poll,
    .wait = p_wait,
};
