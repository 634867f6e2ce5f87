/* The brick store (.rfb): a volume cut into compressed cells on disk.
 *
 * A store holds one volume cut into cells of edge E with RF_GHOST ghost
 * voxels (exactly the cells rf_cell_extract makes), each cell kept in the
 * volume's native type and compressed as one zstd frame. Every byte of the
 * file is covered by a CRC-32 (header, index, each frame): a flipped byte is
 * reported as RF_ECORRUPT with the cell and file offset, never returned as
 * data. The format is documented in docs/brick-store.md.
 *
 * Writing streams: the writer takes z-planes in order and emits each layer
 * of cells as soon as the planes it needs have arrived, so its memory is a
 * few layers of planes, whatever the volume's depth. The file appears at its
 * path only when complete (temporary name, fsync, rename).
 *
 * Threads: an rf_store (an open store) may be shared by any number of threads
 * and providers; it must outlive them. An rf_store_writer is used by one
 * thread at a time (it runs its own compression threads inside). The disk
 * provider (transports/disk/rf_disk.h) renders straight from a store.
 */
#ifndef RAYFRONT_STORE_H
#define RAYFRONT_STORE_H

#include <stddef.h>
#include <stdint.h>
#include <sys/stat.h>
#include <sys/types.h>

#include "rayfront/export.h"
#include "rayfront/gen.h"
#include "rayfront/grid.h"
#include "rayfront/status.h"
#include "rayfront/view.h"
#include "rayfront/volume.h"

#ifdef __cplusplus
extern "C" {
#endif

/* The format this build writes; it reads versions 1 and 2. Version 2 adds
 * resolution levels (a pyramid): level 0 is the volume, level l + 1 the 2x2x2
 * box mean of level l (docs/brick-store.md, "Levels"). */
#define RF_STORE_FORMAT_VERSION 2
/* The most levels a store holds (level 0 included). */
#define RF_STORE_MAX_LEVELS 32
/* rf_store_writer_settings.levels: as many levels as it takes for the
 * largest axis to fit one cell (rf_levels_auto). */
#define RF_STORE_LEVELS_AUTO (-1)

/* ------------------------------------------------------------------------
 * The system-call seam (SQLite's xSetSystemCall, without the global): every
 * file operation of the store, the writer and the provider goes through one
 * of these, so tests can inject short reads, EIO or a failing fsync. A NULL
 * table, or a NULL member, means the POSIX call.
 */
typedef struct rf_store_io {
  int (*open)(const char *path, int flags, mode_t mode);
  int (*close)(int fd);
  ssize_t (*pread)(int fd, void *buf, size_t n, off_t off);
  ssize_t (*pwrite)(int fd, const void *buf, size_t n, off_t off);
  int (*fsync)(int fd);
  int (*fstat)(int fd, struct stat *st);
  int (*rename)(const char *from, const char *to);
  int (*unlink)(const char *path);
  int (*fadvise)(int fd, off_t off, off_t len, int advice);
  void *reserved[7];
} rf_store_io;

/* ------------------------------------------------------------------------
 * Writer.
 */
typedef struct rf_store_writer rf_store_writer;

typedef struct rf_store_writer_settings {
  int cell;              /* E, cell edge in voxels (16); 2..1024 */
  int zstd_level;        /* zstd compression level (3); ZSTD_minCLevel()..ZSTD_maxCLevel() */
  int threads;           /* compression threads (0 = number of cores) */
  const rf_store_io *io;  /* NULL = POSIX; borrowed, must outlive the writer */
  int levels;            /* resolution levels, level 0 included: 1 (default; 0 means 1)
                          * ..rf_levels_max(dims), or RF_STORE_LEVELS_AUTO */
  int format_version;    /* 0 = RF_STORE_FORMAT_VERSION; 1 writes the version-1 layout
                          * (one level only), for compatibility tests */
  char reserved[24];
} rf_store_writer_settings;

RF_API void rf_store_writer_settings_default(rf_store_writer_settings *s);

/* Start a store for a volume described by info at path. Nothing appears at
 * path until rf_store_writer_finish succeeds; meanwhile the data goes to a
 * temporary file beside it ("path.tmp.PID.N"). *out is owned by the caller
 * (rf_store_writer_close). RF_EINVAL/RF_ERANGE/RF_EDTYPE/RF_EOVERFLOW for bad
 * settings or info, RF_EWRITE if the temporary cannot be created. errbuf (may
 * be NULL) receives one line. */
RF_API rf_status rf_store_writer_open(rf_store_writer **out, const char *path,
                                     const rf_volume_info *info,
                                     const rf_store_writer_settings *s, char *errbuf,
                                     size_t errlen);

/* Append the next nz z-planes (dims[0]*dims[1]*nz voxels of info's type,
 * x fastest, native byte order), borrowed during the call. Planes arrive in
 * order, any number per call. Every layer of cells whose planes are complete
 * is compressed (on the writer's threads) and written before returning; with
 * levels, every two planes of a level make one plane of the next (cascading),
 * so no level is ever held whole.
 * RF_ERANGE if more planes than the volume has. A failure is sticky: the
 * writer then only accepts close. */
RF_API rf_status rf_store_writer_put(rf_store_writer *w, const void *planes, int64_t nz,
                                    char *errbuf, size_t errlen);

/* After the last plane: write the index and header, fsync, rename into
 * place. RF_ETRUNC if planes are missing, RF_EWRITE on an I/O failure (the
 * temporary is then removed). */
RF_API rf_status rf_store_writer_finish(rf_store_writer *w, char *errbuf, size_t errlen);

/* Free the writer, removing the temporary if finish did not succeed. Sets
 * *w to NULL; accepts NULL. */
RF_API void rf_store_writer_close(rf_store_writer **w);

/* Conveniences over the writer. rf_store_write_volume stores a resident
 * volume (borrowed). rf_store_write_dataset generates one of rf-gen's data
 * sets slab by slab straight into the store, holding only a few layers of
 * planes: a 2048^3 store can be made in little memory. */
RF_API rf_status rf_store_write_volume(const char *path, const rf_volume *vol,
                                      const rf_store_writer_settings *s, char *errbuf,
                                      size_t errlen);
RF_API rf_status rf_store_write_dataset(const char *path, rf_dataset d, const int64_t dims[3],
                                       const rf_store_writer_settings *s, char *errbuf,
                                       size_t errlen);

/* ------------------------------------------------------------------------
 * Reader.
 */
typedef struct rf_store rf_store;

typedef struct rf_store_open_settings {
  const rf_store_io *io;  /* NULL = POSIX; borrowed, must outlive the store */
  /* 1: read only the opened level's slice of the index, each entry checked
   * on its own (its frame inside the file), without the whole index's
   * checksum and tiling walk. For a file a full open in this process has
   * already checked: a volume's other levels (the light's), where the
   * full check would read every level's entries again. */
  int index_slice;
  char reserved[28];
} rf_store_open_settings;

RF_API void rf_store_open_settings_default(rf_store_open_settings *s);

/* Open a store (its level 0) and check its header and index: magic (RF_EFORMAT), version
 * (RF_EVERSION), both checksums (RF_ECORRUPT), a file shorter than the
 * header promises (RF_ETRUNC), every frame inside the file and the frames
 * tiling the data region exactly (RF_ECORRUPT). Cell frames are checked when
 * read. s may be NULL. *out is owned by the caller (rf_store_close). errbuf
 * (may be NULL) receives one line naming the file, the region and offset. */
RF_API rf_status rf_store_open(rf_store **out, const char *path, const rf_store_open_settings *s,
                              char *errbuf, size_t errlen);
/* The same for one resolution level: the store then behaves in every call
 * (info, grid, cells, verify, identity, the disk provider) as a store of that
 * level's dims and spacing, cells numbered from 0. The whole header and index
 * are still checked. RF_ERANGE, "PATH: level 5 asked for, but the store has 3
 * levels (0..2)", past the last level. */
RF_API rf_status rf_store_open_level(rf_store **out, const char *path, int level,
                                    const rf_store_open_settings *s, char *errbuf,
                                    size_t errlen);
RF_API void rf_store_close(rf_store **d);

typedef struct rf_store_info {
  rf_volume_info volume;      /* of the level opened */
  int version;
  int cell;
  int ghost;
  int zstd_level;
  int levels;                 /* levels in the file (1 for version 1) */
  int level;                  /* the level opened; what follows describes it */
  int64_t cells_total;
  int ncells[3];
  uint64_t file_bytes;
  uint64_t compressed_bytes;  /* sum of frame sizes */
  uint64_t raw_bytes;         /* sum of raw cell sizes (native type, ghosts included) */
  uint64_t max_frame_bytes;
  int64_t constant_cells;     /* cells whose values (ghosts included) are all equal */
  int64_t zero_cells;         /* ... all zero */
  double value_lo, value_hi;  /* over all cells */
} rf_store_info;

RF_API void rf_store_get_info(const rf_store *d, rf_store_info *out);

/* One level of the file, whichever level d was opened at. */
typedef struct rf_store_level_info {
  int64_t dims[3];
  double spacing[3];
  int ncells[3];
  int64_t cells;
  uint64_t compressed_bytes;  /* its frames */
  uint64_t raw_bytes;         /* its cells, native type, ghosts included */
} rf_store_level_info;
/* RF_ERANGE if level is not in 0..levels-1. */
RF_API rf_status rf_store_get_level_info(const rf_store *d, int level, rf_store_level_info *out);
/* The grid the store's cells are cut on (valid until close). */
RF_API const rf_grid *rf_store_grid(const rf_store *d);
RF_API const char *rf_store_path(const rf_store *d);
/* 32 bytes that name the store's contents: its format version, the level
 * opened, header and index CRC-32s, file size and cell count (no I/O). Equal on every host
 * that has a copy of the same store; a stale or different copy differs. */
RF_API void rf_store_identity(const rf_store *d, uint8_t digest[32]);
/* A cell's value range, ghosts included, from the index (no I/O). */
RF_API void rf_store_cell_range(const rf_store *d, int64_t cell, float *lo, float *hi);

/* Read, check and decompress one cell into dst (grid->cell_values floats).
 * RF_ECORRUPT (checksum, size or value range mismatch), RF_ETRUNC, RF_EIO.
 * Allocates its own scratch: for tools and tests; the provider reuses
 * buffers. Thread-safe. */
/* rf_store_read_cell in the store's own type: dst receives cell_values
 * voxels of the store's dtype (no float conversion). */
RF_API rf_status rf_store_read_cell_native(rf_store *d, int64_t cell, void *dst, char *errbuf,
                                           size_t errlen);
RF_API rf_status rf_store_read_cell(rf_store *d, int64_t cell, float *dst, char *errbuf,
                                   size_t errlen);

/* Check every frame (checksum, decompression, size, value range), then
 * every ghost voxel against the cell that owns that voxel (bit for bit:
 * otherwise a render from the store differs from one from the volume); a
 * cell whose ghost differs is bad ("cell 7: ghost voxel (x, y, z) is A, but
 * cell 8 holds B there"). Memory: about one layer of decoded cells. hook (may
 * be NULL) is called for each bad cell with its status and one line; the
 * first bad cell's line also goes to errbuf. *bad (may be NULL) receives the
 * number of bad cells. Returns RF_OK only if every cell is sound. */
typedef void (*rf_store_verify_hook)(void *user, int64_t cell, rf_status s, const char *line);
RF_API rf_status rf_store_verify(rf_store *d, rf_store_verify_hook hook, void *user,
                                int64_t *bad, char *errbuf, size_t errlen);

/* Check that coarse (a store opened at level l + 1) holds the filter of fine
 * (the same file, or another, at level l): every interior voxel of every
 * coarse cell equals, bit for bit, the 2x2x2 mean of fine's voxels below it,
 * computed by the writer's own filter. Each fine cell is read once; memory:
 * nine cells. A cell that differs is bad ("PATH: level 1 cell 7: voxel (x, y,
 * z) is A, but the mean of level 0 is B"); hook, bad, errbuf as for verify.
 * RF_EINVAL if the two do not fit (dims, type, cell edge). */
RF_API rf_status rf_store_verify_filter(rf_store *fine, rf_store *coarse,
                                       rf_store_verify_hook hook, void *user, int64_t *bad,
                                       char *errbuf, size_t errlen);

/* Ask the kernel to drop the store's pages from the page cache
 * (posix_fadvise DONTNEED), for honest cold-read figures. */
RF_API rf_status rf_store_drop_cache(rf_store *d);

/* The first error a provider on this store hit, as one line ("" if none).
 * Provider methods return only a status; this says which cell and where. */
RF_API void rf_store_last_error(rf_store *d, char *buf, size_t len);

/* ------------------------------------------------------------------------
 * Resolution levels, for stores and any multiscale input alike.
 *
 * Level l + 1 has dims ceil(dims_l / 2) on every axis, and spacing chosen so
 * that the world box (dims x spacing) stays level 0's: spacing_l =
 * spacing_0 * dims_0 / dims_l, exactly 2^l spacing_0 where the axis halves
 * evenly. The voxel of level l + 1 at (i, j, k) is the mean of level l's
 * 2x2x2 block at (2i.., 2j.., 2k..), indices past the end clamped to the last
 * voxel; integers rounded to nearest (halves up), float32 summed in double. */

/* Level `level`'s volume description from level 0's. RF_ERANGE if the level
 * is negative or past RF_STORE_MAX_LEVELS, or its spacing leaves the readers'
 * [RF_SPACING_MIN, RF_SPACING_MAX]. */
RF_API rf_status rf_level_info(const rf_volume_info *level0, int level, rf_volume_info *out);
/* The filter above applied `levels` times (>= 0) to a volume held whole
 * (dims, x fastest, type t): *out (the caller frees it) receives that
 * level's voxels, out_dims its dims. A block of a larger volume gives the
 * larger volume's voxels over it where its origin is a multiple of
 * 2^levels and it ends at a multiple of 2^levels or at the volume's end.
 * RF_EINVAL, RF_ENOMEM. */
RF_API rf_status rf_level_volume(rf_dtype t, const void *in, const int64_t dims[3], int levels,
                                 void **out, int64_t out_dims[3]);
/* Levels (level 0 included) down to the first whose largest axis is at most
 * one cell of edge `cell`: 1 when the volume fits a cell already. */
RF_API int rf_levels_auto(const int64_t dims[3], int cell);
/* The most levels worth having: down to 1 x 1 x 1 voxel (at most
 * RF_STORE_MAX_LEVELS). */
RF_API int rf_levels_max(const int64_t dims[3]);

/* The resolution levels of an input, whatever its format: a brick store's
 * (from its header), an OME-Zarr multiscale's (each level's array header
 * through the readers, hints->level; no voxels are read), else one (the
 * input is then not opened: out[0] is zeroed). out[l] (up to max entries)
 * receives level l's description. Returns the count >= 1, or -1 with one
 * line in errbuf when the store or the Zarr group cannot be opened. */
RF_API int rf_input_levels(const char *path, const rf_read_hints *hints, rf_volume_info *out,
                           int max, char *errbuf, size_t errlen);
/* 1 if path is a brick store or a Zarr directory: an input that may have
 * several levels (no file is opened but the first bytes of a store). */
RF_API int rf_input_may_have_levels(const char *path);

/* The world size of one pixel of a view of a box of extent[3] world units
 * (rf_view's framing): parallel, the view plane's side over the longer
 * image side; perspective, at the depth of the box's centre, the vertical
 * field of view over the image height. */
RF_API double rf_pixel_footprint(const rf_camera *cam, const double extent[3], int width,
                                 int height);
/* --level=auto: the coarsest of n levels whose voxel (its largest spacing)
 * is no larger than the pixel footprint (relative tolerance 1e-9, so a
 * footprint of exactly one voxel picks that voxel's level); 0 if even level
 * 0's voxel is larger. spacing[l] is level l's. */
RF_API int rf_level_pick(const rf_camera *cam, const double extent[3], int width, int height,
                         const double (*spacing)[3], int n);


#ifdef __cplusplus
}
#endif

#endif
