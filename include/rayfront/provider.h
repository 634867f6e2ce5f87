/* The cell-provider interface: how the engine gets cell data.
 *
 * The engine knows nothing of threads, files or MPI. One provider instance
 * serves one worker. It says which cells are the worker's home cells (resident,
 * used in place) and loads the others into cache slots the engine owns:
 * request() starts a load and never blocks; poll() reports loads that have
 * completed and never blocks; wait() blocks until at least one has. A provider
 * that must serve peers (MPI) does so inside poll() and wait(), and inside
 * finish(), which the engine calls once its work is done and which returns
 * when every peer is done too.
 *
 * The methods table follows SQLite's VFS: `version` first, methods only ever
 * appended, optional methods may be NULL, and the engine checks
 * `version >= N && method != NULL` before calling a newer or optional one.
 * The engine reaches the methods only through src/provider.c.
 *
 * Threads: a provider instance is used by one thread (its worker) at a time;
 * instances of the same back-end may share state behind the scenes, which the
 * back-end makes safe.
 */
#ifndef RAYFRONT_PROVIDER_H
#define RAYFRONT_PROVIDER_H

#include <stddef.h>
#include <stdint.h>

#include "rayfront/export.h"
#include "rayfront/grid.h"
#include "rayfront/stats.h"
#include "rayfront/status.h"
#include "rayfront/volume.h"

#ifdef __cplusplus
extern "C" {
#endif

/* The newest table this library knows. A back-end writes the number of the
 * table it implements as a literal (1 or 2), never this macro, so a table
 * written for version 2 still says 2 when version 3 appends methods. */
#define RF_PROVIDER_VERSION 2

/* Counters a provider keeps; the engine adds them to the worker's stats. */
typedef struct rf_provider_counters {
  uint64_t decompressions;
  uint64_t bytes_read;
  uint64_t read_calls;
  uint64_t messages;
  uint64_t bytes_sent;
  uint64_t extra_bytes;   /* memory the provider holds beyond the engine's slots */
  uint64_t reserved[8];
} rf_provider_counters;

/* What went wrong last (version 2, last_error): one failure, with the cell
 * and the byte offset where it was found when they are known. */
typedef struct rf_provider_error {
  rf_status status;       /* RF_OK: no error so far */
  int64_t cell;           /* the cell being loaded, or -1 */
  int64_t offset;         /* byte offset in the back-end's file, or -1 */
  char message[512];      /* one line naming the cause (the file, the peer, ...) */
  char reserved[64];
} rf_provider_error;

/* Cell data in the back-end's own terms (version 2). A cell is the box of
 * D^3 voxels of rf_grid (ghosts included), x fastest. Voxels keep the
 * volume's own type; a cell may be a view into a larger array (strides in
 * voxels between rows and between planes), so a resident volume need not be
 * copied into cells. */
typedef struct rf_cell_ref {
  const void *data;       /* voxel (0, 0, 0) of the cell box */
  rf_dtype dtype;         /* the voxels' type */
  int64_t row_stride;     /* voxels from (x, y, z) to (x, y+1, z); D when packed */
  int64_t plane_stride;   /* voxels from (x, y, z) to (x, y, z+1); D^2 when packed */
  int64_t reserved[4];
} rf_cell_ref;

/* Companion channels beside the volume's data cells (version 2): a
 * provider may keep, for every cell, cells of other channels that a render
 * computes and stores (put_cell), on the same grid, at the same home worker
 * and through the same cache. The engine fetches only RF_CHANNEL_DATA so
 * far: the light's transmittance is one grid per process (docs/design.md,
 * "Why one grid per process, not companion cells"), so RF_CHANNEL_LIGHT is
 * reserved and no back-end implements put_cell. */
typedef enum rf_channel {
  RF_CHANNEL_DATA = 0,    /* the volume's voxels */
  RF_CHANNEL_LIGHT = 1    /* reserved: light (transmittance) cells */
} rf_channel;

/* One typed load (version 2, fetch): the engine fills the inputs, owns the
 * request and keeps it alive until poll or wait reports its slot, or until
 * cancel returns. */
typedef struct rf_cell_request {
  int64_t cell;           /* in */
  int slot;               /* in: reported by poll/wait on completion */
  int channel;            /* in: an rf_channel */
  int level;              /* in: resolution level, 0 = full (RF_PROVIDER_CTL_LEVEL) */
  void *buf;              /* in: engine-owned room for a packed copy */
  size_t buf_bytes;       /* in: its size (D^3 voxels of the cell's type) */
  rf_cell_ref ref;        /* out, valid once reported: buf, or the back-end's
                           * own memory (zero copy), valid until release */
  int64_t reserved[4];
} rf_cell_request;

/* control() operations (version 2). An operation a back-end does not know
 * answers RF_ENOTSUP, so a tool can offer an option only where it works. */
enum {
  RF_PROVIDER_CTL_DROP_PAGE_CACHE = 1, /* arg NULL: drop the back-end's files from the
                                        * page cache (honest cold reads) */
  RF_PROVIDER_CTL_LATENCY_MS = 2,      /* arg const double *: delay added per remote fetch */
  RF_PROVIDER_CTL_IO_THREADS = 3,      /* arg int *: the I/O threads in use (out) */
  RF_PROVIDER_CTL_BACKEND_STATS = 4,   /* arg the back-end's own stats struct (out),
                                        * e.g. rf_disk_provider_stats */
  RF_PROVIDER_CTL_SUM_FLOATS = 5,      /* arg rf_provider_sum *: see below */
  RF_PROVIDER_CTL_LEVEL = 6,           /* arg rf_provider_level *: see below */
  RF_PROVIDER_CTL_IMMEDIATE = 7        /* arg int * (out): 1 if every fetch is complete when
                                        * fetch returns (the next poll reports it), so a
                                        * request made ahead hides nothing: the ray-front
                                        * then fetches on activation (rf_fetch_ahead) */
};

/* RF_PROVIDER_CTL_LEVEL: get ready to serve fetches of resolution level
 * `level` >= 1 (rf_cell_request.level), the 2x2x2 box filter applied
 * `level` times to the provider's own volume (rf_level_info; integers
 * rounded to nearest, halves up, float32 summed in double: the brick
 * store's pyramid), cut into `grid`, the engine's grid of that level (the
 * same cell edge). RF_OK once it can; RF_EINVAL if its cells of that level
 * would not be grid's; RF_ERANGE if it has no such level (a store built
 * without it); RF_ENOTSUP (or no control method) if it serves no level
 * but 0. Nothing of such a level is home: every cell is fetched. The engine
 * asks it before a light sweep at rf_render_settings.shadow_level
 * (docs/design.md, "The light from a coarser level"); shm computes the
 * level, disk reads it from the store, mpi ranks make it from their home
 * cells and share it. */
typedef struct rf_provider_level {
  int level;              /* in, >= 1 */
  rf_grid grid;           /* in */
  float *lo, *hi;         /* in: room for grid.cells_total floats each, or NULL */
  int ranges;             /* out: 1 if lo and hi received each cell's value range
                           * (ghosts included), so that empty cells are skipped */
  int64_t reserved[2];
} rf_provider_level;

/* RF_PROVIDER_CTL_SUM_FLOATS: a collective over the workers of a render.
 * Every worker calls it once with an array of the same n; on return each
 * holds the element-wise sum over the workers, and peers were served
 * meanwhile. A back-end answers it only if its workers always render at
 * the same time (mpi). values NULL asks without summing: RF_OK if it can
 * sum over `workers` workers, RF_EINVAL if it has another number of them
 * (then some share of the work would have no worker), RF_ENOTSUP (or no
 * control method) if it cannot sum. The engine uses it to split the light
 * sweep's segments between the workers (docs/design.md, "The light
 * sweep"). */
typedef struct rf_provider_sum {
  float *values;          /* in and out */
  int64_t n;
  int64_t workers;        /* the render's worker count: RF_EINVAL unless the
                           * back-end has exactly that many */
  int64_t reserved[2];
} rf_provider_sum;

typedef struct rf_provider_methods {
  int version;            /* the table's version: a literal, 1 or 2 */
  const char *name;       /* "shm", "disk", "mpi", ... */
  size_t state_size;      /* bytes of private state rf_provider_open allocates */

  /* Version 1. */
  /* Initialise the zeroed state from the back-end's own config. Required. */
  rf_status (*open)(void *state, const void *config);
  /* Release everything open acquired. Required; called once, even after a
   * failed open. */
  void (*close)(void *state);
  /* Fill the grid. Required. */
  rf_status (*describe)(void *state, rf_grid *grid);
  /* Per-cell value range, ghosts included: lo[c], hi[c] for every cell
   * (arrays of grid->cells_total). Optional: NULL disables skipping. */
  rf_status (*cell_ranges)(void *state, float *lo, float *hi);
  /* 1 if the cell is resident at this worker. Required. */
  int (*is_home)(void *state, int64_t cell);
  /* The stored floats of a home cell, valid until close. Required if any
   * cell is home, unless the table serves typed cells (cell_type, home_ref
   * and fetch, version 2), which the engine then uses instead. */
  rf_status (*home_cell)(void *state, int64_t cell, const float **data);
  /* Start loading a non-home cell into slot (an engine-owned buffer of
   * grid->cell_values floats, dst). Must not block. Required, unless the
   * table serves typed cells. */
  rf_status (*request)(void *state, int64_t cell, int slot, float *dst);
  /* Report up to max slots whose load completed since the last call, in
   * slots[], their count in *n. Must not block. Required. */
  rf_status (*poll)(void *state, int *slots, int max, int *n);
  /* Like poll, but block until *n >= 1. RF_EPROVIDER if nothing is in
   * flight. Required. */
  rf_status (*wait)(void *state, int *slots, int max, int *n);
  /* The engine is done with a slot's contents. Optional. */
  void (*release)(void *state, int slot);
  /* The worker has finished; return when all peers have (serving them
   * meanwhile). Optional. */
  rf_status (*finish)(void *state);
  /* Read the counters. Optional. */
  rf_status (*counters)(void *state, rf_provider_counters *out);

  /* Version 2. Every method is optional. */
  /* Describe the most recent failure of any method (what the tools print).
   * Sets out->status to RF_OK if there was none. */
  rf_status (*last_error)(void *state, rf_provider_error *out);
  /* A back-end-specific operation (RF_PROVIDER_CTL_*); RF_ENOTSUP for one it
   * does not know. */
  rf_status (*control)(void *state, int op, void *arg);
  /* After finish: be ready for another render on the same instance
   * (collective where the back-end has peers). A provider without it serves
   * one render. */
  rf_status (*restart)(void *state);
  /* A digest that names the volume's contents and layout, equal at every
   * worker that serves the same volume (32 bytes; the back-end documents
   * what it covers). Lets peers check that they agree. */
  rf_status (*identity)(void *state, uint8_t digest[32]);
  /* The type the back-end keeps cells in (the volume's own). The engine
   * uses cell_type, home_ref and fetch when a table has all three, and the
   * version-1 float methods otherwise. */
  rf_status (*cell_type)(void *state, rf_dtype *out);
  /* A home cell in its own type, as a view (valid until close). */
  rf_status (*home_ref)(void *state, int64_t cell, int channel, rf_cell_ref *out);
  /* Start a typed load (see rf_cell_request). Must not block. */
  rf_status (*fetch)(void *state, rf_cell_request *req);
  /* Stop the loads of slots[0, n): on return the back-end neither writes
   * their buffers nor reports them. For a render that is abandoned. */
  rf_status (*cancel)(void *state, const int *slots, int n);
  /* Keep a cell of a companion channel computed by the engine (copied; at
   * the cell's home worker, or in the back-end's companion store). */
  rf_status (*put_cell)(void *state, int channel, int64_t cell, const rf_cell_ref *src);
} rf_provider_methods;

typedef struct rf_provider rf_provider;

/* Allocate methods->state_size bytes of zeroed state and call open(state,
 * config). The methods table and config must outlive the provider (the table
 * is borrowed). *out is owned by the caller. */
RF_API rf_status rf_provider_open(rf_provider **out, const rf_provider_methods *methods,
                                  const void *config);
/* Call close and free; sets *p to NULL; accepts NULL. */
RF_API void rf_provider_close(rf_provider **p);
RF_API const char *rf_provider_name(const rf_provider *p);
/* The back-end's private state (for back-end-specific calls). */
RF_API void *rf_provider_state(rf_provider *p);
RF_API const rf_provider_methods *rf_provider_get_methods(const rf_provider *p);

/* The provider's last failure as one line into buf (len bytes), "" if none
 * or if the back-end cannot say (a version-1 table). */
RF_API void rf_provider_last_error(rf_provider *p, char *buf, size_t len);
/* A back-end-specific operation; RF_ENOTSUP if the back-end lacks it. */
RF_API rf_status rf_provider_control(rf_provider *p, int op, void *arg);

/* ---- The registry: back-ends by name, for tools and bindings. ---- */
/* What a tool knows when it opens a volume through a back-end it does not
 * know: the path and the options every back-end understands. */
typedef struct rf_source_settings {
  const char *volume;      /* path (borrowed) */
  rf_read_hints hints;     /* for formats that need them */
  int cell;                /* cell edge in voxels */
  int cell_given;          /* 1: cell was asked for explicitly and must be honoured */
  int workers;             /* provider instances to configure, one per worker thread */
  uint64_t seed;           /* seeds back-ends that deal cells to homes at random */
  int io_threads;          /* per instance, 0 = the back-end's default */
  /* A volume already in memory, used instead of reading `volume` by the
   * back-ends that hold cells in memory (shm); borrowed during source_open.
   * NULL: read the path. */
  const rf_volume *resident;
  char reserved[52];
} rf_source_settings;

/* A volume opened by a back-end for s->workers workers of one process. */
typedef struct rf_source {
  rf_grid grid;
  double lo, hi;                 /* the volume's value range (the tf's default) */
  const void *const *configs;    /* per worker: the config for methods->open */
  void *impl;                    /* the back-end's */
} rf_source;

/* Everything a tool needs to use one back-end without knowing it. */
typedef struct rf_provider_entry {
  const char *name;                    /* "shm", "disk", "mpi" */
  const char *summary;                 /* one line for --help */
  const rf_provider_methods *methods;  /* NULL: lives in another library (mpi) */
  int one_worker_per_process;          /* 1: workers are processes (MPI ranks) and
                                        * source_open is NULL */
  /* Open the volume: fill *out (zeroed by the caller). On failure, one line
   * in errbuf and out left for source_close. */
  rf_status (*source_open)(rf_source *out, const rf_source_settings *s, char *errbuf,
                           size_t errlen);
  /* Release what source_open acquired (after every provider on it closed). */
  void (*source_close)(rf_source *src);
  void *reserved[4];
} rf_provider_entry;

/* The back-end named name, or NULL. The table lists shm, disk and mpi;
 * mpi's entry has no methods here (they are librayfront-mpi's
 * rf_mpi_methods) and only a build with that library can run it. */
RF_API const rf_provider_entry *rf_provider_find(const char *name);
/* The i-th entry (0-based), NULL past the last. */
RF_API const rf_provider_entry *rf_provider_entry_at(int i);

#ifdef __cplusplus
}
#endif

#endif
