/* The MPI provider's methods table: the engine's view of one rank's worker.
 * The methods are thin: the state is the rank's rf_mpi (mpi_load.c) and the
 * protocol lives in mpi_fetch.c. Cells keep the volume's type everywhere:
 * the resident home cells, the messages and the engine's slots (typed
 * fetch); the version-1 request converts a reply to floats. The provider
 * holds no cell memory beyond the engine's slots: replies land straight in
 * them and are served straight from the resident home cells. */
#include <limits.h>
#include <stdlib.h>
#include <string.h>

#include "mpi/mpi_internal.h"

typedef struct mpi_state {
  rf_mpi *m;
  uint64_t messages0, bytes0; /* the rank's counters when this render began */
  int *ready;                 /* slots of coarser-level cells, copied, not yet reported */
  int nready, cap;
} mpi_state;

static rf_status mpi_open(void *state, const void *config) {
  const rf_mpi_config *c = config;
  mpi_state *st = state;
  if (!c || !c->mpi) return RF_EINVAL;
  st->m = c->mpi;
  st->messages0 = c->mpi->epoch_messages;
  st->bytes0 = c->mpi->epoch_bytes;
  return RF_OK;
}

static void mpi_close(void *state) { free(((mpi_state *)state)->ready); }

/* A coarser level's cell: a local copy (every rank holds the level),
 * reported at the next poll or wait. */
static rf_status level_fetch(mpi_state *st, rf_cell_request *req) {
  const rf_mpi *m = st->m;
  if (st->nready == st->cap) {
    int cap = st->cap ? 2 * st->cap : 16;
    int *r = realloc(st->ready, (size_t)cap * sizeof *r);
    if (!r) return RF_ENOMEM;
    st->ready = r;
    st->cap = cap;
  }
  rf_status s = rf__mpi_level_cell(m, req->level, req->cell, req->buf);
  if (s != RF_OK) return s;
  st->ready[st->nready++] = req->slot;
  return RF_OK;
}

/* The copied cells first: they are ready at once. */
static int drain_ready(mpi_state *st, int *slots, int max) {
  int k = st->nready < max ? st->nready : max;
  if (k <= 0) return 0;
  memcpy(slots, st->ready, (size_t)k * sizeof *slots);
  memmove(st->ready, st->ready + k, (size_t)(st->nready - k) * sizeof *slots);
  st->nready -= k;
  return k;
}

static rf_status mpi_describe(void *state, rf_grid *grid) {
  *grid = ((mpi_state *)state)->m->grid;
  return RF_OK;
}

static rf_status mpi_cell_ranges(void *state, float *lo, float *hi) {
  const rf_mpi *m = ((mpi_state *)state)->m;
  for (int64_t c = 0; c < m->grid.cells_total; c++) {
    lo[c] = m->lo[c];
    hi[c] = m->hi[c];
  }
  return RF_OK;
}

static int mpi_is_home(void *state, int64_t cell) {
  const rf_mpi *m = ((mpi_state *)state)->m;
  return cell >= 0 && cell < m->grid.cells_total && m->local[cell] >= 0;
}

static rf_status mpi_home_ref(void *state, int64_t cell, int channel, rf_cell_ref *out) {
  const rf_mpi *m = ((mpi_state *)state)->m;
  if (channel != RF_CHANNEL_DATA) return RF_ENOTSUP;
  if (!mpi_is_home(state, cell)) return RF_EINVAL;
  memset(out, 0, sizeof *out);
  out->data = rf__mpi_home_data(m, cell);
  out->dtype = m->dtype;
  out->row_stride = m->grid.cell_dim;
  out->plane_stride = (int64_t)m->grid.cell_dim * m->grid.cell_dim;
  return RF_OK;
}

static rf_status mpi_request(void *state, int64_t cell, int slot, float *dst) {
  if (!dst) return RF_EINVAL;
  return rf__mpi_request(((mpi_state *)state)->m, cell, slot, NULL, dst);
}

static rf_status mpi_fetch(void *state, rf_cell_request *req) {
  const rf_mpi *m = ((mpi_state *)state)->m;
  if (!req || !req->buf) return RF_EINVAL;
  if (req->channel != RF_CHANNEL_DATA || req->level < 0 || req->level > RF_SHADOW_LEVEL_MAX)
    return RF_ENOTSUP;
  if (req->buf_bytes < m->cell_bytes) return RF_EINVAL;
  memset(&req->ref, 0, sizeof req->ref);
  req->ref.data = req->buf;
  req->ref.dtype = m->dtype;
  req->ref.row_stride = m->grid.cell_dim;
  req->ref.plane_stride = (int64_t)m->grid.cell_dim * m->grid.cell_dim;
  if (req->level > 0) return level_fetch(state, req);
  if (req->cell < 0 || req->cell >= m->grid.cells_total) return RF_EINVAL;
  return rf__mpi_request(((mpi_state *)state)->m, req->cell, req->slot, req->buf, NULL);
}

static rf_status mpi_cell_type(void *state, rf_dtype *out) {
  *out = ((mpi_state *)state)->m->dtype;
  return RF_OK;
}

/* The copied cells, then a poll for the rest (which serves peers), if
 * there is room left for it. */
static rf_status poll_after(mpi_state *st, int k, int *slots, int max, int *n) {
  rf_status s = RF_OK;
  *n = 0;
  if (max - k > 0) s = rf__mpi_poll(st->m, slots + k, max - k, n);
  *n += k;
  return s;
}

static rf_status mpi_poll(void *state, int *slots, int max, int *n) {
  mpi_state *st = state;
  if (max < 1) return rf__mpi_poll(st->m, slots, max, n);
  return poll_after(st, drain_ready(st, slots, max), slots, max, n);
}

static rf_status mpi_wait(void *state, int *slots, int max, int *n) {
  mpi_state *st = state;
  const int k = max > 0 ? drain_ready(st, slots, max) : 0;
  if (k > 0) return poll_after(st, k, slots, max, n);
  return rf__mpi_wait(st->m, slots, max, n);
}

static rf_status mpi_finish(void *state) { return rf_mpi_finish(((mpi_state *)state)->m); }

/* Since the last render finished: one render's figures, however many came before. */
static rf_status mpi_counters(void *state, rf_provider_counters *out) {
  const mpi_state *st = state;
  *out = (rf_provider_counters){0};
  out->messages = st->m->messages - st->messages0;
  out->bytes_sent = st->m->bytes_sent - st->bytes0;
  return RF_OK;
}

/* The sum over the ranks (RF_PROVIDER_CTL_SUM_FLOATS): every rank renders
 * at once, so the engine may split work between them and sum. Peers are
 * served while the reduction runs: a rank still in its light sweep may need
 * our cells. The reduction's messages are MPI's and are not counted as
 * fetch messages. */
static rf_status mpi_sum(rf_mpi *m, rf_provider_sum *sum) {
  if (!sum) return RF_EINVAL;
  if (sum->workers != m->size) return RF_EINVAL; /* a share would go uncomputed */
  if (!sum->values) return RF_OK;                /* only asked */
  if (sum->n < 0 || sum->n > INT_MAX) return RF_ERANGE;
  MPI_Request req;
  if (MPI_Iallreduce(MPI_IN_PLACE, sum->values, (int)sum->n, MPI_FLOAT, MPI_SUM, m->comm,
                     &req) != MPI_SUCCESS)
    return RF_EPEER;
  return rf_mpi_wait_serving(m, &req);
}

/* Latency injection: the delay every remote fetch of this rank waits for;
 * and the sum. */
static rf_status mpi_control(void *state, int op, void *arg) {
  rf_mpi *m = ((mpi_state *)state)->m;
  if (op == RF_PROVIDER_CTL_SUM_FLOATS) return mpi_sum(m, arg);
  if (op == RF_PROVIDER_CTL_LEVEL) return rf__mpi_level(m, arg);
  if (op != RF_PROVIDER_CTL_LATENCY_MS) return RF_ENOTSUP;
  const double *ms = arg;
  if (!ms || !(*ms >= 0.0) || *ms > 1e6) return RF_ERANGE;
  m->latency_s = *ms * 1e-3;
  return RF_OK;
}

static rf_status mpi_restart(void *state) {
  mpi_state *st = state;
  rf_status s = rf_mpi_restart(st->m);
  st->messages0 = st->m->epoch_messages;
  st->bytes0 = st->m->epoch_bytes;
  return s;
}

/* The volume's rf_volume_identity, checked equal on every rank at create. */
static rf_status mpi_identity(void *state, uint8_t digest[32]) {
  memcpy(digest, ((mpi_state *)state)->m->identity, 32);
  return RF_OK;
}

const rf_provider_methods rf_mpi_methods = {
    .version = 2,
    .name = "mpi",
    .state_size = sizeof(mpi_state),
    .open = mpi_open,
    .close = mpi_close,
    .describe = mpi_describe,
    .cell_ranges = mpi_cell_ranges,
    .is_home = mpi_is_home,
    .home_cell = NULL, /* home cells keep the volume's type: home_ref */
    .request = mpi_request,
    .poll = mpi_poll,
    .wait = mpi_wait,
    .release = NULL,
    .finish = mpi_finish,
    .counters = mpi_counters,
    .control = mpi_control,
    .restart = mpi_restart,
    .identity = mpi_identity,
    .cell_type = mpi_cell_type,
    .home_ref = mpi_home_ref,
    .fetch = mpi_fetch,
};
