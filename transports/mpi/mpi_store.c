/* Loading a rank's home cells from a brick store (.rfb): the store's index
 * gives the grid without touching cell data, then only this rank's home cells
 * are read, checked and decompressed, one by one, straight into the rank's
 * store of home cells. No rank reads another rank's cells, and no rank ever
 * holds more than its own share. The store's cell edge is the grid's: the
 * cells are cut already (a requested edge must match if cell_must_match). */
#include <ctype.h>
#include <string.h>

#include "rayfront/store.h"
#include "mpi/mpi_internal.h"
#include "rf_internal.h"

int rf__mpi_is_store(const char *path) {
  static const char ext[] = ".rfb";
  size_t n = strlen(path), m = sizeof ext - 1;
  if (n < m) return 0;
  for (size_t i = 0; i < m; i++)
    if (tolower((unsigned char)path[n - m + i]) != ext[i]) return 0;
  return 1;
}

static rf_status read_home(rf_mpi *m, rf_store *d, char *errbuf, size_t errlen) {
  for (int64_t c = 0; c < m->grid.cells_total; c++) {
    if (m->local[c] < 0) continue;
    void *dst = (char *)m->store + (size_t)m->local[c] * m->cell_bytes;
    rf_status st = rf_store_read_cell_native(d, c, dst, errbuf, errlen);
    if (st != RF_OK) return st;
    rf_store_cell_range(d, c, &m->lo[c], &m->hi[c]);
  }
  return RF_OK;
}

rf_status rf__mpi_load_store(rf_mpi *m, const rf_mpi_settings *s, uint64_t dims[3],
                             char *errbuf, size_t errlen) {
  rf_store *d = NULL;
  rf_status st = rf_store_open_level(&d, s->volume, s->hints.level, NULL, errbuf, errlen);
  if (st != RF_OK) return st;
  m->grid = *rf_store_grid(d);
  rf_store_info info;
  rf_store_get_info(d, &info);
  m->dtype = info.volume.dtype;
  for (int i = 0; i < 3; i++) dims[i] = (uint64_t)m->grid.dims[i];
  if (s->cell_must_match && s->cell != m->grid.cell) {
    st = rf__errf(errbuf, errlen, RF_EINVAL,
                  "%s: the store's cells are %d voxels, not %d (rebuild with rf-brick build "
                  "--cell=%d)", s->volume, m->grid.cell, s->cell, s->cell);
    goto done;
  }
  st = rf__mpi_alloc_home(m, s->seed);
  if (st != RF_OK) {
    rf__errf(errbuf, errlen, st, "%s: %s", s->volume, rf_strerror(st));
    goto done;
  }
  st = read_home(m, d, errbuf, errlen);
  if (st == RF_OK) { /* the light's coarser levels come from the same file */
    m->store_path = strdup(s->volume);
    m->store_level = (int)s->hints.level;
    if (!m->store_path) st = rf__errf(errbuf, errlen, RF_ENOMEM, "%s: out of memory", s->volume);
  }
done:
  rf_store_close(&d);
  return st;
}
