/* The light's coarser levels under MPI (RF_PROVIDER_CTL_LEVEL;
 * docs/design.md, "The light from a coarser level"). Level L is small (the
 * auto level keeps it at most 512 voxels a side), so every rank holds all
 * of it, whole, in the volume's type, and a fetch of one of its cells is a
 * local copy: counted as a fetch, with no message.
 *
 * No rank holds level 0 whole, but each can make the part of level L that
 * lies over its own home cells: where the cell edge E is a multiple of 2^L,
 * a level-L voxel's 2^L-voxel block (clamped at the volume's end) lies in
 * one level-0 cell, so the filter applied L times to a home cell's voxels
 * gives exactly the level's voxels over that cell (rf_level_volume). Each
 * rank writes its cells' part into a zeroed array and a bitwise OR over
 * the ranks (one rank contributes every voxel) gives every rank the level,
 * the same bits shm and the store's pyramid hold. Where the volume is a
 * brick store that has the level, every rank reads the cells it fetches
 * from that level of the store instead (from_store). Built once per level,
 * collectively, the first time a render asks for it: every rank asks at the
 * same point of the same render. */
#include <limits.h>
#include <stdlib.h>
#include <string.h>

#include "mpi/mpi_internal.h"
#include "rayfront/store.h"
#include "rf_internal.h"

/* This rank's home cells' part of level L into dense (level dims ld). */
static rf_status own_part(rf_mpi *m, int L, unsigned char *dense, const int64_t ld[3]) {
  const rf_grid *g = &m->grid;
  const int E = g->cell, G = g->ghost, D = g->cell_dim;
  const size_t vs = rf_dtype_size(m->dtype);
  unsigned char *blk = malloc((size_t)E * E * E * vs);
  if (!blk) return RF_ENOMEM;
  rf_status st = RF_OK;
  for (int64_t c = 0; st == RF_OK && c < g->cells_total; c++) {
    if (m->local[c] < 0) continue;
    int cc[3];
    int64_t e[3], o[3];
    rf_grid_cell_coords(g, c, cc);
    for (int a = 0; a < 3; a++) {
      o[a] = (int64_t)cc[a] * E;
      e[a] = g->dims[a] - o[a] < E ? g->dims[a] - o[a] : E;
    }
    const unsigned char *h = rf__mpi_home_data(m, c);
    for (int64_t z = 0; z < e[2]; z++) /* the cell's own voxels, no ghosts */
      for (int64_t y = 0; y < e[1]; y++)
        memcpy(blk + (size_t)((z * e[1] + y) * e[0]) * vs,
               h + (size_t)(((z + G) * D + (y + G)) * D + G) * vs, (size_t)e[0] * vs);
    void *lv = NULL;
    int64_t od[3];
    st = rf_level_volume(m->dtype, blk, e, L, &lv, od);
    for (int64_t z = 0; st == RF_OK && z < od[2]; z++)
      for (int64_t y = 0; y < od[1]; y++) {
        const int64_t x0 = o[0] >> L, y0 = (o[1] >> L) + y, z0 = (o[2] >> L) + z;
        memcpy(dense + (size_t)((z0 * ld[1] + y0) * ld[0] + x0) * vs,
               (const unsigned char *)lv + (size_t)((z * od[1] + y) * od[0]) * vs,
               (size_t)od[0] * vs);
      }
    free(lv);
  }
  free(blk);
  return st;
}

/* Level L from the brick store the volume came from, where it has that
 * level (level store_level + L of the same file, the same filter's bits):
 * the level kept open, its cells' ranges from the index, and each cell the
 * light sweep fetches read from it then (as the disk provider does), so a
 * rank decodes only the cells its slabs need, with no filtering and no
 * exchange. *used 0 (and RF_OK) where the volume is no store or the store
 * lacks the level. */
static rf_status from_store(rf_mpi *m, int L, rf__mpi_lvl *lv, const int64_t ld[3], int *used) {
  *used = 0;
  if (!m->store_path) return RF_OK;
  rf_store *d = NULL;
  rf_store_info in;
  char err[256];
  rf_store_open_settings os;
  rf_store_open_settings_default(&os);
  os.index_slice = 1; /* the volume's load checked the whole index */
  if (rf_store_open_level(&d, m->store_path, m->store_level + L, &os, err, sizeof err) != RF_OK)
    return RF_OK; /* no such level: the ranks make it */
  rf_store_get_info(d, &in);
  const rf_grid *g = rf_store_grid(d);
  int same = in.volume.dtype == m->dtype && g->cell == lv->grid.cell && g->ghost == lv->grid.ghost;
  for (int a = 0; a < 3; a++) same = same && g->dims[a] == ld[a];
  if (!same) {
    rf_store_close(&d);
    return RF_OK;
  }
  for (int64_t c = 0; c < g->cells_total; c++) rf_store_cell_range(d, c, &lv->lo[c], &lv->hi[c]);
  lv->store = d;
  *used = 1;
  return RF_OK;
}

/* *stored becomes 1 only where every rank read the level from the store. */
static rf_status all_stored(rf_mpi *m, int *stored) {
  MPI_Request req;
  if (MPI_Iallreduce(MPI_IN_PLACE, stored, 1, MPI_INT, MPI_MIN, m->comm, &req) != MPI_SUCCESS)
    return RF_EPEER;
  return rf_mpi_wait_serving(m, &req);
}

/* OR over the ranks, in pieces MPI's int counts can hold, serving peers. */
static rf_status or_ranks(rf_mpi *m, unsigned char *p, size_t n) {
  for (size_t at = 0; at < n;) {
    const size_t k = n - at < (size_t)1 << 30 ? n - at : (size_t)1 << 30;
    MPI_Request req;
    if (MPI_Iallreduce(MPI_IN_PLACE, p + at, (int)k, MPI_BYTE, MPI_BOR, m->comm, &req) !=
        MPI_SUCCESS)
      return RF_EPEER;
    rf_status st = rf_mpi_wait_serving(m, &req);
    if (st != RF_OK) return st;
    at += k;
  }
  return RF_OK;
}

static rf_status build(rf_mpi *m, int L) {
  rf_volume_info i0, il;
  memset(&i0, 0, sizeof i0);
  for (int a = 0; a < 3; a++) {
    i0.dims[a] = m->grid.dims[a];
    i0.spacing[a] = m->grid.spacing[a];
  }
  i0.dtype = m->dtype;
  rf__mpi_lvl *lv = &m->lv[L];
  rf_status st = rf_level_info(&i0, L, &il);
  if (st == RF_OK) st = rf_grid_init(&lv->grid, &il, m->grid.cell);
  const size_t vs = rf_dtype_size(m->dtype);
  const size_t n = st == RF_OK ? (size_t)(il.dims[0] * il.dims[1] * il.dims[2]) * vs : 0;
  const size_t nc = st == RF_OK ? (size_t)lv->grid.cells_total : 0;
  if (st == RF_OK && (!(lv->lo = malloc(nc * sizeof(float))) ||
                      !(lv->hi = malloc(nc * sizeof(float)))))
    st = RF_ENOMEM;
  int stored = 0;
  if (st == RF_OK) st = from_store(m, L, lv, il.dims, &stored);
  /* every rank the same status, then the same way: read by all, or made */
  st = rf_mpi_agree(m->comm, st, NULL, 0);
  if (st == RF_OK) st = all_stored(m, &stored);
  if (st == RF_OK && !stored) {
    rf_store_close(&lv->store); /* a rank that opened the level where another could not */
    st = (lv->data = calloc(n, 1)) ? own_part(m, L, lv->data, il.dims) : RF_ENOMEM;
  }
  /* every rank goes into the OR, or none does */
  st = rf_mpi_agree(m->comm, st, NULL, 0);
  if (st == RF_OK && !stored) st = or_ranks(m, lv->data, n);
  void *cell = st == RF_OK && !stored ? malloc(lv->grid.cell_values * vs) : NULL;
  if (st == RF_OK && !stored && !cell) st = RF_ENOMEM;
  for (size_t c = 0; st == RF_OK && !stored && c < nc; c++) { /* the ranges, as a load sees them */
    st = rf_cell_extract_native(&lv->grid, m->dtype, lv->data, 0, il.dims[2], (int64_t)c, cell);
    if (st == RF_OK)
      rf_values_minmax_native(m->dtype, cell, lv->grid.cell_values, &lv->lo[c], &lv->hi[c]);
  }
  free(cell);
  st = rf_mpi_agree(m->comm, st, NULL, 0);
  if (st != RF_OK) {
    rf__mpi_level_free(lv);
    return st;
  }
  lv->ready = 1;
  return RF_OK;
}

rf_status rf__mpi_level(rf_mpi *m, rf_provider_level *q) {
  if (!q || q->level < 1) return RF_EINVAL;
  if (q->level > RF_SHADOW_LEVEL_MAX) return RF_ERANGE;
  const int L = q->level;
  if (m->grid.cell % (1 << L) != 0) return RF_EINVAL; /* a level voxel would straddle cells */
  rf_status st = m->lv[L].ready ? RF_OK : build(m, L);
  if (st != RF_OK) return st;
  const rf_grid *g = &m->lv[L].grid;
  for (int a = 0; a < 3; a++)
    if (g->dims[a] != q->grid.dims[a]) return RF_EINVAL;
  if (g->cell != q->grid.cell || g->cells_total != q->grid.cells_total) return RF_EINVAL;
  if (q->lo && q->hi) {
    memcpy(q->lo, m->lv[L].lo, (size_t)g->cells_total * sizeof *q->lo);
    memcpy(q->hi, m->lv[L].hi, (size_t)g->cells_total * sizeof *q->hi);
    q->ranges = 1;
  }
  return RF_OK;
}

rf_status rf__mpi_level_cell(const rf_mpi *m, int L, int64_t cell, void *dst) {
  const rf__mpi_lvl *lv = &m->lv[L];
  if (L < 1 || L > RF_SHADOW_LEVEL_MAX || !lv->ready) return RF_ENOTSUP;
  if (cell < 0 || cell >= lv->grid.cells_total) return RF_EINVAL;
  if (lv->store) return rf_store_read_cell_native(lv->store, cell, dst, NULL, 0);
  return rf_cell_extract_native(&lv->grid, m->dtype, lv->data, 0, lv->grid.dims[2], cell, dst);
}

void rf__mpi_level_free(rf__mpi_lvl *lv) {
  rf_store_close(&lv->store);
  free(lv->data);
  free(lv->lo);
  free(lv->hi);
  memset(lv, 0, sizeof *lv);
}
