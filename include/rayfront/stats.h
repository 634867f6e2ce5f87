/* Run statistics: the counters of docs/design.md, "Counters", per worker and totals,
 * and their JSON form (rf-render --stats). */
#ifndef RAYFRONT_STATS_H
#define RAYFRONT_STATS_H

#include <stdint.h>
#include <stdio.h>

#include "rayfront/export.h"
#include "rayfront/status.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct rf_worker_stats {
  uint64_t rays;           /* rays cast (that hit the volume box) */
  uint64_t samples;        /* samples taken */
  uint64_t cells_needed;   /* per phase, distinct non-home cells sampled, summed */
  uint64_t fetches;        /* non-home cell loads asked of the provider */
  uint64_t refetches;      /* loads of a cell loaded before in the same phase */
  uint64_t wasted_fetches; /* loads of a cell in which no sample was taken */
  uint64_t cache_hits;     /* baselines: accesses served from the cache */
  uint64_t decompressions; /* disk provider */
  uint64_t bytes_read;
  uint64_t read_calls;
  uint64_t messages;       /* mpi provider */
  uint64_t bytes_sent;
  uint64_t phases;
  uint64_t skipped_cells;  /* FTBL cells dropped because they are empty */
  double render_s;         /* time in the sweep */
  double stall_s;          /* time waiting for cells */
  uint64_t peak_cache_bytes;
  /* The light sweep (shadows): light rays (one per light-grid node), their
   * samples, the distinct non-home cells it sampled, its loads of non-home
   * cells, the loads after a cell's first (0: thrashless), and its time
   * (also part of render_s). All 0 without shadows. */
  uint64_t light_rays;
  uint64_t light_samples;
  uint64_t light_cells_needed;
  uint64_t light_fetches;
  uint64_t light_refetches;
  double light_s;
  /* Skipping inside a cell (shaded or lit): the cells whose empty-block
   * mask this worker made. The threads of one rf_render_threads share their
   * masks, so there each cell's is made once, by one of them. */
  uint64_t block_masks;
  /* Time from the start of the render to the end of its first phase (set-up,
   * the light sweep and that phase; part of render_s): what the render's
   * first frames cost beyond a later phase's, in fresh pages, masks and
   * cold caches. 0 if no phase ended. */
  double first_phase_s;
} rf_worker_stats;

/* Add b's counters into a (times and peaks: maximum). */
RF_API void rf_worker_stats_add(rf_worker_stats *a, const rf_worker_stats *b);

/* What a run was; strings are borrowed. */
typedef struct rf_run_info {
  const char *provider;
  const char *traversal;
  int workers;
  int frames;
  int cache_cells;
  int cell;
  int64_t cells_total;
  int width, height;
  double wall_s;
  int level;              /* the resolution level rendered (0 = full) */
  int shadow_res;         /* with shadows: the light grid's spacing R in voxels, */
  int shadow_level;       /* and the level the light came from (written in "light") */
} rf_run_info;

/* Write the stats JSON: the run info and the totals at the top level
 * ("phases" is the per-worker maximum), and "per_worker": one object per
 * worker. Writes to a temporary name and renames. */
RF_API rf_status rf_stats_write_json(const char *path, const rf_run_info *run,
                                     const rf_worker_stats *per_worker, int workers,
                                     char *errbuf, size_t errlen);

#ifdef __cplusplus
}
#endif

#endif
