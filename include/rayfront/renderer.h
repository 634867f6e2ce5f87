/* A renderer that lasts: the volume opened through a back-end once, its
 * providers kept open, the ray-front's cells kept between renders (up to
 * each render's cache_cells per worker, rf_cell_cache), and any number of
 * renders on them. Tools, the viewer
 * and bindings render through it, so what is opened once (a store's index,
 * a volume cut into cells) is not opened again per frame.
 *
 * Threads: one render at a time per renderer (rf_renderer_render is
 * serialised by the renderer); rf_renderer_cancel may be called from any
 * thread.
 */
#ifndef RAYFRONT_RENDERER_H
#define RAYFRONT_RENDERER_H

#include "rayfront/export.h"
#include "rayfront/grid.h"
#include "rayfront/image.h"
#include "rayfront/provider.h"
#include "rayfront/render.h"
#include "rayfront/stats.h"
#include "rayfront/status.h"
#include "rayfront/volume.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct rf_renderer rf_renderer;

typedef struct rf_renderer_settings {
  const char *provider;       /* a registry name of an in-process back-end ("shm") */
  const char *volume;         /* the path the back-end opens (borrowed during open) */
  const rf_volume *resident;  /* or a volume in memory (shm; borrowed during open) */
  rf_read_hints hints;        /* for formats that need them */
  int cell;                   /* cell edge in voxels (RF_DEFAULT_CELL) */
  int cell_given;             /* 1: an explicit cell, which a store must match */
  int workers;                /* worker threads (1); every render uses this many */
  uint64_t seed;              /* home assignment (1); every render uses this seed */
  int io_threads;             /* per provider, 0 = the back-end's default */
  char reserved[64];
} rf_renderer_settings;

RF_API void rf_renderer_settings_default(rf_renderer_settings *s);

/* Open the volume and one provider per worker. RF_EINVAL for an unknown or
 * out-of-process back-end (mpi), else the back-end's status, with one line in
 * errbuf (may be NULL). *out is owned by the caller. */
RF_API rf_status rf_renderer_open(rf_renderer **out, const rf_renderer_settings *s,
                                  char *errbuf, size_t errlen);
/* Close the providers and the volume; sets *r to NULL; accepts NULL. */
RF_API void rf_renderer_close(rf_renderer **r);

RF_API const rf_grid *rf_renderer_grid(const rf_renderer *r);
/* The volume's value range (a transfer function's default range). */
RF_API void rf_renderer_value_range(const rf_renderer *r, double *lo, double *hi);
RF_API const char *rf_renderer_provider(const rf_renderer *r);

/* Render s (its workers and seed must equal the renderer's: RF_EINVAL
 * otherwise) into img, s->width x s->height x s->frames. per_worker (may be
 * NULL) receives each worker's counters (room for the renderer's workers).
 * s->cancel, if NULL, is the renderer's own flag (rf_renderer_cancel).
 * A failure leaves one line in errbuf naming the cause (the provider's last
 * error where it has one). RF_EABORT after a cancel; the renderer stays
 * usable. */
RF_API rf_status rf_renderer_render(rf_renderer *r, const rf_render_settings *s, rf_image *img,
                                    rf_worker_stats *per_worker, char *errbuf, size_t errlen);
/* Stop the render in progress (it returns RF_EABORT). Never lost: called
 * while no render runs (before one starts, or too late for the last to
 * stop), it cancels the next render, which returns RF_EABORT at once. The
 * render that returns RF_EABORT consumes the cancel; the one after starts
 * afresh. Any thread. */
RF_API void rf_renderer_cancel(rf_renderer *r);
/* Withdraw a cancel no render has consumed yet (e.g. one that came too late
 * to stop a render that finished anyway). Any thread. */
RF_API void rf_renderer_cancel_clear(rf_renderer *r);
/* Cells the workers hold between renders, summed over workers. */
RF_API int64_t rf_renderer_cells_held(const rf_renderer *r);

#ifdef __cplusplus
}
#endif

#endif
