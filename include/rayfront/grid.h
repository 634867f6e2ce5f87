/* The cell grid: how a volume is cut into cubic cells (bricks) with ghost
 * voxels, and which worker is each cell's home.
 *
 * A cell of edge E covers voxels [c*E, min((c+1)*E, N)) on each axis and is
 * stored with G ghost voxels on every side, as a cube of D = E + 2G voxels
 * per edge, x fastest (in the volume's type, or as floats). Stored voxel (a,b,c) of cell (cx,cy,cz) is volume voxel
 * (cx*E - G + a, ...), clamped to the volume: so every cell holds exactly the
 * voxels its samples read, and ghosts outside the volume repeat the border
 * voxel. Cells are numbered x fastest: id = cx + nx*(cy + ny*cz).
 */
#ifndef RAYFRONT_GRID_H
#define RAYFRONT_GRID_H

#include <stddef.h>
#include <stdint.h>

#include "rayfront/export.h"
#include "rayfront/status.h"
#include "rayfront/volume.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Ghost width every provider must store: trilinear sampling needs 1, and the
 * central-difference gradient for shading needs one more. */
#define RF_GHOST 2

/* The cell edge of an in-memory volume (rf-render's --cell, the renderer's
 * and Python's cell) when none is given: 32, where a cell visit's fixed
 * work (the ray's step to the next cell, its lane refill, the batch's sort)
 * is spread over twice the samples it is at 16 (docs/BENCHMARKS.md, "The
 * default cell"). A brick store keeps the edge it was written with. */
#define RF_DEFAULT_CELL 32

typedef struct rf_grid {
  int64_t dims[3];     /* volume voxels per axis */
  double spacing[3];   /* world units per voxel */
  int cell;            /* E: cell edge in voxels */
  int ghost;           /* G: ghost voxels per side (RF_GHOST) */
  int ncells[3];       /* cells per axis: ceil(dims / E) */
  int64_t cells_total; /* product of ncells */
  int cell_dim;        /* D = E + 2G */
  size_t cell_values;  /* D^3: voxels in one stored cell */
} rf_grid;

/* Fill a grid for a volume and a cell edge (2 <= cell <= 1024). RF_EINVAL for
 * a bad edge, RF_EOVERFLOW if the cell count does not fit in 2^31. */
RF_API rf_status rf_grid_init(rf_grid *g, const rf_volume_info *info, int cell);

RF_API int64_t rf_grid_cell_id(const rf_grid *g, int cx, int cy, int cz);
RF_API void rf_grid_cell_coords(const rf_grid *g, int64_t id, int c[3]);

/* Copy one cell, ghosts included, out of a slab of z-planes of a volume:
 * slab holds planes [z0, z0+nz) of a volume of type dtype and dims g->dims,
 * and must cover the cell's clamped z range, [max(0,cz*E-G),
 * min(N, (cz+1)*E+G)) (RF_ERANGE otherwise). dst receives g->cell_values
 * floats (the values converted exactly to float). A whole volume is the slab
 * z0 = 0, nz = dims[2]. */
RF_API rf_status rf_cell_extract(const rf_grid *g, rf_dtype dtype, const void *slab,
                                 int64_t z0, int64_t nz, int64_t cell, float *dst);

/* rf_cell_extract in the volume's own type: dst receives g->cell_values
 * voxels of dtype (g->cell_values * rf_dtype_size(dtype) bytes). */
RF_API rf_status rf_cell_extract_native(const rf_grid *g, rf_dtype dtype, const void *slab,
                                        int64_t z0, int64_t nz, int64_t cell, void *dst);

/* The z-planes a cell's extraction needs: [*zlo, *zhi). */
RF_API void rf_cell_z_range(const rf_grid *g, int64_t cell, int64_t *zlo, int64_t *zhi);

/* Smallest and largest of the n floats at v (NaNs ignored). */
RF_API void rf_values_minmax(const float *v, size_t n, float *lo, float *hi);
/* The same for n voxels of type t at v, as floats (exact). */
RF_API void rf_values_minmax_native(rf_dtype t, const void *v, size_t n, float *lo, float *hi);

/* Balanced pseudo-random home assignment: home[c] in [0, workers) for every
 * cell, a seeded shuffle dealt round-robin, so counts differ by at most one
 * and the same (cells, workers, seed) always gives the same table, on every
 * machine. home must hold cells entries. */
RF_API rf_status rf_home_assign(int64_t cells, int workers, uint64_t seed, int32_t *home);

#ifdef __cplusplus
}
#endif

#endif
