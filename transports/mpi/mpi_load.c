/* The MPI provider's resident data: the rank's home cells and every cell's
 * value range, set up collectively by rf_mpi_create. Home cells are the
 * rf_home_assign table's (workers = ranks), the same as the shm provider's.
 * Each cell's range is computed by its home rank alone and shared with a
 * bitwise OR (exactly one rank contributes each cell's bits), so every rank
 * holds exactly the ranges a single process would compute. Every failure is
 * agreed on by all ranks before anyone goes on, so an error on one rank ends
 * them all with the same message instead of a hang. */
#define _GNU_SOURCE /* sched_getaffinity, CPU_COUNT */
#include <limits.h>
#include <math.h>
#include <sched.h>
#include <unistd.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "mpi/mpi_internal.h"
#include "rf_internal.h"

void rf_mpi_settings_default(rf_mpi_settings *s) {
  memset(s, 0, sizeof *s);
  s->comm = MPI_COMM_WORLD;
  rf_read_hints_default(&s->hints);
  s->cell = 16;
  s->seed = 1;
}

rf_status rf_mpi_agree(MPI_Comm comm, rf_status st, char *errbuf, size_t errlen) {
  int rank = 0, size = 1, mine, first = INT_MAX;
  if (MPI_Comm_rank(comm, &rank) != MPI_SUCCESS || MPI_Comm_size(comm, &size) != MPI_SUCCESS)
    return RF_EPEER;
  /* A real cause outranks RF_EABORT (a rank stopped because another failed). */
  mine = st == RF_OK ? INT_MAX : st == RF_EABORT ? size + rank : rank;
  if (MPI_Allreduce(&mine, &first, 1, MPI_INT, MPI_MIN, comm) != MPI_SUCCESS) return RF_EPEER;
  if (first == INT_MAX) return RF_OK;
  int root = first % size, code = (int)st;
  if (MPI_Bcast(&code, 1, MPI_INT, root, comm) != MPI_SUCCESS) return RF_EPEER;
  if (errbuf && errlen > 0 && errlen <= INT_MAX) {
    if (rank == root) errbuf[errlen - 1] = '\0';
    if (MPI_Bcast(errbuf, (int)errlen, MPI_CHAR, root, comm) != MPI_SUCCESS) return RF_EPEER;
  }
  return (rf_status)code;
}

static rf_status check_settings(const rf_mpi_settings *s, char *errbuf, size_t errlen) {
  if (!s->volume) return rf__errf(errbuf, errlen, RF_EINVAL, "no volume given");
  if (!(s->latency_ms >= 0.0) || !isfinite(s->latency_ms))
    return rf__errf(errbuf, errlen, RF_ERANGE, "latency %g ms: want a finite value >= 0",
                    s->latency_ms);
  if (s->wait < RF_MPI_WAIT_AUTO || s->wait > RF_MPI_WAIT_SLEEP)
    return rf__errf(errbuf, errlen, RF_EINVAL, "wait policy %d: want 0, 1 or 2", s->wait);
  if (!(s->peer_timeout_s >= 0.0) || !isfinite(s->peer_timeout_s))
    return rf__errf(errbuf, errlen, RF_ERANGE, "peer timeout %g s: want a finite value >= 0",
                    s->peer_timeout_s);
  if (!(s->bandwidth_mbs >= 0.0) || !isfinite(s->bandwidth_mbs))
    return rf__errf(errbuf, errlen, RF_ERANGE, "bandwidth %g MB/s: want a finite value >= 0",
                    s->bandwidth_mbs);
  return RF_OK;
}

/* Home table, local index and store for this rank's home cells. */
rf_status rf__mpi_alloc_home(rf_mpi *m, uint64_t seed) {
  int64_t n = m->grid.cells_total;
  m->home = malloc((size_t)n * sizeof *m->home);
  m->local = malloc((size_t)n * sizeof *m->local);
  m->lo = calloc((size_t)n, sizeof *m->lo);
  m->hi = calloc((size_t)n, sizeof *m->hi);
  if (!m->home || !m->local || !m->lo || !m->hi) return RF_ENOMEM;
  rf_status s = rf_home_assign(n, m->size, seed, m->home);
  if (s != RF_OK) return s;
  for (int64_t c = 0; c < n; c++) m->local[c] = m->home[c] == m->rank ? m->nhome++ : -1;
  size_t bytes;
  if (rf__mul_size(m->grid.cell_values, rf_dtype_size(m->dtype), &m->cell_bytes) ||
      rf__mul_size((size_t)m->nhome, m->cell_bytes, &bytes))
    return RF_EOVERFLOW;
  m->store = malloc(bytes ? bytes : 1);
  return m->store ? RF_OK : RF_ENOMEM;
}

/* A rolling window of consecutive z-planes [z0, z0+nz) of the volume, as
 * rf_volume_slabs delivers them: enough for one layer of cells. */
typedef struct plane_window {
  rf_volume_slabs *in;
  unsigned char *buf;
  size_t plane; /* bytes per plane */
  int64_t z0, nz;
} plane_window;

/* Make the window hold exactly [lo, hi): drop planes below lo (slide the
 * rest down), then read up to hi. lo never decreases between calls. */
static rf_status window_cover(plane_window *w, int64_t lo, int64_t hi, char *errbuf,
                              size_t errlen) {
  int64_t drop = lo - w->z0 < w->nz ? lo - w->z0 : w->nz;
  if (drop > 0) {
    memmove(w->buf, w->buf + (size_t)drop * w->plane, (size_t)(w->nz - drop) * w->plane);
    w->nz -= drop;
  }
  w->z0 = lo;
  int64_t have = w->z0 + w->nz;
  if (have >= hi) return RF_OK;
  rf_status st = rf_volume_slabs_read(w->in, hi - have, w->buf + (size_t)w->nz * w->plane, errbuf,
                                      errlen);
  if (st == RF_OK) w->nz = hi - w->z0;
  return st;
}

/* Cut this rank's home cells of layer cz out of the window; note ranges. */
static rf_status extract_layer(rf_mpi *m, const plane_window *w, rf_dtype dtype, int cz) {
  for (int cy = 0; cy < m->grid.ncells[1]; cy++)
    for (int cx = 0; cx < m->grid.ncells[0]; cx++) {
      int64_t c = rf_grid_cell_id(&m->grid, cx, cy, cz);
      if (m->local[c] < 0) continue;
      void *dst = (char *)m->store + (size_t)m->local[c] * m->cell_bytes;
      rf_status s = rf_cell_extract_native(&m->grid, dtype, w->buf, w->z0, w->nz, c, dst);
      if (s != RF_OK) return s;
      rf_values_minmax_native(dtype, dst, m->grid.cell_values, &m->lo[c], &m->hi[c]);
    }
  return RF_OK;
}

/* Stream the volume layer by layer of cells: each layer's planes (its cells
 * plus ghosts) are read into the window, its home cells cut out, and the
 * window slid on, so the rank holds at most E + 2G planes at a time. */
static rf_status extract_home(rf_mpi *m, rf_volume_slabs *in, const char *path, char *errbuf,
                              size_t errlen) {
  const rf_volume_info *vi = rf_volume_slabs_info(in);
  plane_window w = {in, NULL, (size_t)vi->dims[0] * (size_t)vi->dims[1] * rf_dtype_size(vi->dtype),
                    0, 0};
  int64_t span = (int64_t)m->grid.cell + 2 * m->grid.ghost;
  rf_status st = RF_OK;
  if (span > vi->dims[2]) span = vi->dims[2];
  if (!(w.buf = malloc(w.plane * (size_t)span)))
    return rf__errf(errbuf, errlen, RF_ENOMEM, "%s: no memory for %lld planes", path,
                    (long long)span);
  for (int cz = 0; cz < m->grid.ncells[2] && st == RF_OK; cz++) {
    int64_t lo, hi;
    rf_cell_z_range(&m->grid, rf_grid_cell_id(&m->grid, 0, 0, cz), &lo, &hi);
    if ((st = window_cover(&w, lo, hi, errbuf, errlen)) != RF_OK) break;
    if ((st = extract_layer(m, &w, vi->dtype, cz)) != RF_OK)
      rf__errf(errbuf, errlen, st, "%s: %s", path, rf_strerror(st));
  }
  free(w.buf);
  return st;
}

/* This rank's part of create for a raw, NRRD, NIfTI or MetaImage volume,
 * before anything is agreed. The planes are streamed (rf_volume_slabs) and
 * only the home cells kept: no rank ever holds the whole volume. (A brick
 * store is read cell by cell: mpi_store.c.) */
static rf_status load_local(rf_mpi *m, const rf_mpi_settings *s, uint64_t dims[3],
                            char *errbuf, size_t errlen) {
  rf_volume_slabs *in = NULL;
  rf_status st = rf_volume_slabs_open(s->volume, &s->hints, &in, errbuf, errlen);
  if (st != RF_OK) return st;
  const rf_volume_info *vi = rf_volume_slabs_info(in);
  for (int i = 0; i < 3; i++) dims[i] = (uint64_t)vi->dims[i];
  st = rf_grid_init(&m->grid, vi, s->cell);
  if (st != RF_OK) {
    rf__errf(errbuf, errlen, st, "cell %d: %s", s->cell, rf_strerror(st));
    goto done;
  }
  m->dtype = vi->dtype;
  if ((st = rf__mpi_alloc_home(m, s->seed)) != RF_OK) {
    rf__errf(errbuf, errlen, st, "%s: %s", s->volume, rf_strerror(st));
    goto done;
  }
  st = extract_home(m, in, s->volume, errbuf, errlen);
done:
  rf_volume_slabs_close(&in);
  return st;
}

/* Every rank must have read the same volume (a hostfile run may see
 * different files under one path). */
static rf_status same_volume(rf_mpi *m, const uint64_t dims[3], char *errbuf, size_t errlen) {
  uint64_t ref[3] = {dims[0], dims[1], dims[2]};
  if (MPI_Bcast(ref, 3, MPI_UINT64_T, 0, m->comm) != MPI_SUCCESS) return RF_EPEER;
  if (ref[0] == dims[0] && ref[1] == dims[1] && ref[2] == dims[2]) return RF_OK;
  return rf__errf(errbuf, errlen, RF_EFORMAT,
                  "volume is %llux%llux%llu here but %llux%llux%llu on rank 0",
                  (unsigned long long)dims[0], (unsigned long long)dims[1],
                  (unsigned long long)dims[2], (unsigned long long)ref[0],
                  (unsigned long long)ref[1], (unsigned long long)ref[2]);
}

static rf_status share_ranges(rf_mpi *m) {
  int n = (int)m->grid.cells_total;
  if (MPI_Allreduce(MPI_IN_PLACE, m->lo, n, MPI_UINT32_T, MPI_BOR, m->comm) != MPI_SUCCESS ||
      MPI_Allreduce(MPI_IN_PLACE, m->hi, n, MPI_UINT32_T, MPI_BOR, m->comm) != MPI_SUCCESS)
    return RF_EPEER;
  int any = 0;
  for (int c = 0; c < n; c++) {
    float lo = m->lo[c], hi = m->hi[c];
    if (!(lo <= hi)) continue; /* no value in the cell (all NaN) */
    if (!any || lo < m->vlo) m->vlo = lo;
    if (!any || hi > m->vhi) m->vhi = hi;
    any = 1;
  }
  return RF_OK;
}

static void prefix_rank(int rank, int size, char *errbuf, size_t errlen) {
  if (!errbuf || errlen == 0 || size < 2) return;
  char tmp[1024];
  snprintf(tmp, sizeof tmp, "rank %d: %s", rank, errbuf);
  snprintf(errbuf, errlen, "%s", tmp);
}

/* One step every rank takes, then agrees on: every rank ends up with the
 * lowest failing rank's message, with that rank's number in front unless
 * every rank failed (then it is everyone's problem, e.g. a missing file). */
rf_status rf__mpi_agreed(rf_mpi *m, rf_status st, char *errbuf, size_t errlen) {
  int mine = st != RF_OK, failed = 0;
  if (MPI_Allreduce(&mine, &failed, 1, MPI_INT, MPI_SUM, m->comm) != MPI_SUCCESS)
    return RF_EPEER;
  if (failed == 0) return RF_OK;
  if (st != RF_OK) {
    if (errbuf && errlen && !errbuf[0]) snprintf(errbuf, errlen, "%s", rf_strerror(st));
    if (failed < m->size) prefix_rank(m->rank, m->size, errbuf, errlen); /* not everyone's */
  }
  return rf_mpi_agree(m->comm, st, errbuf, errlen);
}

/* Ranks on this node against the cores they may run on together: the union
 * of their affinity masks (bound ranks see one core each, unbound ones all). */
static int node_has_core_per_rank(MPI_Comm comm) {
  MPI_Comm node;
  int local = 1, roomy = 0;
  cpu_set_t mine, *all = NULL;
  if (sched_getaffinity(0, sizeof mine, &mine) != 0) return 0;
  if (MPI_Comm_split_type(comm, MPI_COMM_TYPE_SHARED, 0, MPI_INFO_NULL, &node) != MPI_SUCCESS)
    return 0;
  MPI_Comm_size(node, &local);
  all = malloc((size_t)local * sizeof *all);
  if (all && MPI_Allgather(&mine, (int)sizeof mine, MPI_BYTE, all, (int)sizeof mine, MPI_BYTE,
                           node) == MPI_SUCCESS) {
    for (int r = 1; r < local; r++) CPU_OR(&all[0], &all[0], &all[r]);
    roomy = CPU_COUNT(&all[0]) >= local;
  }
  free(all);
  MPI_Comm_free(&node);
  return roomy;
}

static rf_status open_comm(rf_mpi *m, MPI_Comm comm) {
  m->comm = MPI_COMM_NULL;
  if (MPI_Comm_dup(comm, &m->comm) != MPI_SUCCESS) return RF_EPEER;
  MPI_Comm_set_errhandler(m->comm, MPI_ERRORS_RETURN);
  MPI_Comm_rank(m->comm, &m->rank);
  MPI_Comm_size(m->comm, &m->size);
  m->fifo_head = malloc((size_t)m->size * sizeof *m->fifo_head);
  m->fifo_tail = malloc((size_t)m->size * sizeof *m->fifo_tail);
  if (!m->fifo_head || !m->fifo_tail) return RF_ENOMEM;
  for (int i = 0; i < m->size; i++) m->fifo_head[i] = m->fifo_tail[i] = -1;
  return RF_OK;
}

static void free_state(rf_mpi *m) {
  rf__mpi_free_fetch(m);
  for (int l = 0; l <= RF_SHADOW_LEVEL_MAX; l++) rf__mpi_level_free(&m->lv[l]);
  free(m->store_path);
  m->store_path = NULL;
  free(m->home);
  free(m->local);
  free(m->store);
  free(m->lo);
  free(m->hi);
  free(m->fifo_head);
  free(m->fifo_tail);
  if (m->comm != MPI_COMM_NULL) MPI_Comm_free(&m->comm);
  free(m);
}

/* Every rank must see the same volume file (a hostfile run may find a stale
 * or different copy under one path): its rf_volume_identity, which reads a
 * fixed sample of it, against rank 0's, before anyone streams the planes. */
static rf_status same_identity(rf_mpi *m, const char *path, char *errbuf, size_t errlen) {
  uint8_t ref[32];
  memcpy(ref, m->identity, sizeof ref);
  if (MPI_Bcast(ref, 32, MPI_BYTE, 0, m->comm) != MPI_SUCCESS) return RF_EPEER;
  if (memcmp(ref, m->identity, sizeof ref) == 0) return RF_OK;
  char here[17], there[17]; /* the 32 bytes folded to 8, for the line */
  for (int i = 0; i < 8; i++) {
    snprintf(here + 2 * i, 3, "%02x", m->identity[i] ^ m->identity[i + 8] ^
                                          m->identity[i + 16] ^ m->identity[i + 24]);
    snprintf(there + 2 * i, 3, "%02x", ref[i] ^ ref[i + 8] ^ ref[i + 16] ^ ref[i + 24]);
  }
  return rf__errf(errbuf, errlen, RF_EFORMAT,
                  "%s is not the same volume as on rank 0 (identity %s here, %s there)", path,
                  here, there);
}

rf_status rf_mpi_create(rf_mpi **out, const rf_mpi_settings *s, char *errbuf, size_t errlen) {
  uint64_t dims[3] = {0, 0, 0};
  if (!out || !s) return RF_EINVAL;
  *out = NULL;
  if (errbuf && errlen) errbuf[0] = '\0';
  rf_mpi *m = calloc(1, sizeof *m);
  if (!m) return RF_ENOMEM; /* before any collective: MPI_Abort is the tool's call */
  rf_status st = open_comm(m, s->comm);
  if (st == RF_EPEER) goto fail;
  if (st == RF_OK) st = check_settings(s, errbuf, errlen);
  if (st == RF_OK) st = rf_volume_identity(s->volume, m->identity, errbuf, errlen);
  if (st != RF_EPEER) st = rf__mpi_agreed(m, st, errbuf, errlen);
  if (st == RF_OK) st = rf__mpi_agreed(m, same_identity(m, s->volume, errbuf, errlen), errbuf, errlen);
  if (st == RF_OK)
    st = rf__mpi_is_store(s->volume) ? rf__mpi_load_store(m, s, dims, errbuf, errlen)
                                     : load_local(m, s, dims, errbuf, errlen);
  st = rf__mpi_agreed(m, st, errbuf, errlen);
  if (st == RF_OK) st = rf__mpi_agreed(m, same_volume(m, dims, errbuf, errlen), errbuf, errlen);
  if (st == RF_OK) st = share_ranges(m);
  if (st != RF_OK) goto fail;
  int roomy = node_has_core_per_rank(m->comm); /* collective: every rank calls it */
  m->spin = s->wait == RF_MPI_WAIT_SPIN || (s->wait == RF_MPI_WAIT_AUTO && roomy);
  m->latency_s = s->latency_ms * 1e-3;
  m->peer_timeout_s = s->peer_timeout_s;
  m->byte_s = s->bandwidth_mbs > 0.0 ? 1.0 / (s->bandwidth_mbs * 1e6) : 0.0;
  *out = m;
  return RF_OK;
fail:
  m->finished = 1;
  free_state(m);
  return st;
}

void rf_mpi_close(rf_mpi **pm) {
  if (!pm || !*pm) return;
  rf_mpi *m = *pm;
  if (!m->finished) rf_mpi_finish(m);
  free_state(m);
  *pm = NULL;
}

const rf_grid *rf_mpi_grid(const rf_mpi *m) { return &m->grid; }
int rf_mpi_rank(const rf_mpi *m) { return m->rank; }
int rf_mpi_size(const rf_mpi *m) { return m->size; }
MPI_Comm rf_mpi_comm(const rf_mpi *m) { return m->comm; }
int64_t rf_mpi_home_count(const rf_mpi *m) { return m->nhome; }

void rf_mpi_value_range(const rf_mpi *m, double *lo, double *hi) {
  *lo = m->vlo;
  *hi = m->vhi;
}
