/* Rendering: the ray-front engine and the baseline traversals.
 *
 * rf_worker_render renders one worker's share of an animation (its screen
 * stripes, every frame) through its provider. rf_render_threads runs several
 * workers as threads over one provider instance each, into one image.
 *
 * Frame f's camera is the settings' camera with azimuth + f * rotate. Frames
 * whose front-to-back cell order is the same (parallel: the same octant of
 * the view direction; perspective: the eye in the same cell) are grouped into
 * phases of at most frames_per_phase frames and rendered in one sweep.
 *
 * Threads: settings are read-only during a render and may be shared.
 */
#ifndef RAYFRONT_RENDER_H
#define RAYFRONT_RENDER_H

#include <stdint.h>

#include "rayfront/export.h"
#include "rayfront/image.h"
#include "rayfront/provider.h"
#include "rayfront/stats.h"
#include "rayfront/status.h"
#include "rayfront/tf.h"
#include "rayfront/view.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef enum rf_traversal {
  RF_TRAVERSAL_RAYFRONT = 0,
  RF_TRAVERSAL_SCANLINE = 1,
  RF_TRAVERSAL_SPIRAL = 2,
  RF_TRAVERSAL_HILBERT = 3,
  RF_TRAVERSAL_COUNT = 4  /* how many there are (not a traversal) */
} rf_traversal;

/* "rayfront", "scanline", "spiral", "hilbert"; NULL if unknown. */
RF_API const char *rf_traversal_name(rf_traversal t);
RF_API rf_status rf_traversal_parse(const char *name, rf_traversal *out);

/* Called by each worker after it has finished every cell of one wave layer
 * (one value of the front-to-back key) of a phase's sweep: the partial image
 * then shows the ray-front. Layers are numbered from 0 within the phase and
 * every worker calls the hook for every layer, so a hook may synchronise
 * workers. Return non-zero to abort the render (RF_EABORT): the hook must
 * then return non-zero to every worker at that layer. A worker that fails on
 * its own before its last call makes one last call with layer = -1 (and
 * phase = first_frame = -1) instead, so a synchronising hook can release the
 * others; its return value is ignored. Only the ray-front calls the hook. */
typedef int (*rf_layer_hook)(void *user, int worker, int phase, int first_frame,
                             int layer, int layers);

/* Called by rf_render_threads once per phase, after every worker has
 * finished it: frames [first_frame, first_frame + frames) of the image are
 * complete and no worker writes them again, so the hook may write them out
 * and release them (rf_image_release_frames). Calls come one at a time,
 * phases in order, from a worker thread; a worker starts a phase only once
 * the hook has had the phase two before it, so a streamed image
 * (rf_image_create_streamed) holds at most two phases' frames. Return
 * non-zero to abort the render (RF_EABORT). rf_worker_render alone never
 * calls it. */
typedef int (*rf_phase_hook)(void *user, int phase, int first_frame, int frames);

/* Progress: work done so far out of total, per worker. */
typedef void (*rf_progress_hook)(void *user, int worker, uint64_t done, uint64_t total);

/* The light grid's default node spacing in voxels (rf_render_settings.shadow_res 0). */
#define RF_SHADOW_RES_DEFAULT 4
/* The coarsest light level rf_render_settings.shadow_level may name. */
#define RF_SHADOW_LEVEL_MAX 10

/* When a ray-front worker fetches its non-home cells
 * (rf_render_settings.fetch_ahead; docs/design.md, "Fetching on
 * activation"). Every mode renders the same bits and loads a cell at most
 * once a sweep. */
typedef enum rf_fetch_ahead {
  RF_FETCH_AHEAD_AUTO = 0,   /* ahead, unless the provider's fetches are immediate
                              * (RF_PROVIDER_CTL_IMMEDIATE: shm), then on activation */
  RF_FETCH_AHEAD_ALWAYS = 1, /* ahead: up to C cells past the active one that a live
                              * ray will still sample (the paper's window) */
  RF_FETCH_AHEAD_NEVER = 2   /* on activation: the active cell, if a ray waits there
                              * (a cell whose fetch is slow then stalls the worker) */
} rf_fetch_ahead;

typedef struct rf_render_settings {
  int width, height;        /* image size in pixels */
  int frames;               /* >= 1 */
  rf_camera camera;         /* frame 0 */
  double rotate;            /* degrees of azimuth added per frame */
  double step;              /* sample spacing in world units, > 0 */
  const rf_tf *tf;          /* borrowed; must be prepared for step */
  int shading;              /* headlight Blinn-Phong on the gradient */
  int skip_empty;           /* exact empty-space skipping (default 1) */
  float opacity_threshold;  /* early ray termination at this opacity (0.99) */
  rf_traversal traversal;
  int cache_cells;          /* C >= 1: non-home cells a worker may hold */
  int stripe;               /* rows per screen stripe; 0 = auto (the default) */
  int workers;              /* total workers (threads or ranks) */
  int frames_per_phase;     /* 0 = auto: as many as the ray budget allows */
  uint64_t ray_budget_bytes;/* auto phases: ray memory per worker (512 MiB) */
  uint64_t seed;            /* home assignment */
  rf_layer_hook on_layer;   /* optional */
  rf_progress_hook on_progress; /* optional */
  void *user;               /* passed to the hooks */
  /* Optional: the render stops with RF_EABORT soon after *cancel becomes
   * non-zero (set from any thread; read between cells and between rays). A
   * viewer drops a stale frame this way. Threads only: under MPI every rank
   * must be cancelled alike. */
  const volatile int *cancel;
  rf_phase_hook on_phase;   /* optional */
  /* A directional light (docs/design.md, "Light and shadows"): with light
   * set, it replaces the headlight. light_azimuth / light_elevation give the
   * direction towards the light in degrees, as the camera's azimuth and
   * elevation do, fixed to the world (rotate does not move it). shadows
   * attenuates it by the transmittance along that direction, read from a
   * light grid with nodes every shadow_res voxels (0: the default, 4),
   * computed by one light sweep per render. shadows implies light.
   * shadow_level L > 0 computes that transmittance from the volume's
   * resolution level L (each voxel the 2x2x2 mean of level L - 1's, as in a
   * brick store's pyramid: docs/design.md, "The light from a coarser
   * level"), 8^L times fewer voxels to read; shadow_res must then be a
   * multiple of 2^L. The provider must serve that level
   * (RF_PROVIDER_CTL_LEVEL): shm computes it, disk reads it from the
   * store, mpi ranks make it from their home cells. */
  double light_azimuth, light_elevation;
  int light;
  int shadows;
  int shadow_res;
  int shadow_level;
  rf_fetch_ahead fetch_ahead; /* RF_FETCH_AHEAD_AUTO (the default) */
  char reserved[12];
} rf_render_settings;

RF_API void rf_render_settings_default(rf_render_settings *s);
/* The light level a volume of dims voxels asks for (rf-render's
 * --shadow-level=auto, before the provider's limit): the first level whose
 * largest axis, halved L times rounding up, is at most 512 voxels (0 up to
 * 512 a side, 2 at 2048), at most RF_SHADOW_LEVEL_MAX. Without an explicit
 * spacing the auto light grid is RF_SHADOW_RES_DEFAULT << L voxels apart. */
RF_API int rf_shadow_level_for(const int64_t dims[3]);
/* Validate settings (RF_EINVAL / RF_ERANGE), naming the field in errbuf. */
RF_API rf_status rf_render_settings_check(const rf_render_settings *s, char *errbuf,
                                          size_t errlen);

/* Render worker `worker` of s->workers: its stripes of every frame into img
 * (which must be s->width x s->height x s->frames; other pixels untouched),
 * loading cells through prov (borrowed). stats receives the worker's
 * counters. */
RF_API rf_status rf_worker_render(const rf_render_settings *s, rf_provider *prov, int worker,
                                  rf_image *img, rf_worker_stats *stats);

/* Run s->workers workers as threads, worker w through provs[w]. per_worker
 * must hold s->workers entries. Returns the first failing worker's status,
 * preferring a real cause to RF_EABORT (workers stopped by a hook because
 * another failed). */
RF_API rf_status rf_render_threads(const rf_render_settings *s, rf_provider **provs,
                                   rf_image *img, rf_worker_stats *per_worker);

/* A worker's cells kept between sweeps and between renders: the ray-front
 * keeps up to cache_cells non-home cells when a sweep ends, and the next
 * sweep (of this render or a later one through the same cache and provider)
 * uses any it needs without a fetch; they count as cache hits, not fetches.
 * A cache is bound to the provider it was filled from: used with another
 * (or another cache size), it starts empty. One cache per worker; not
 * shared between threads. */
typedef struct rf_cell_cache rf_cell_cache;
RF_API rf_status rf_cell_cache_open(rf_cell_cache **out);
/* Frees the cells; sets *c to NULL; accepts NULL. */
RF_API void rf_cell_cache_close(rf_cell_cache **c);
/* Cells held (slots loaded or loading). */
RF_API int rf_cell_cache_cells(const rf_cell_cache *c);

/* rf_worker_render and rf_render_threads with caller-owned caches (one per
 * worker, borrowed; NULL entries or a NULL array: a cache for this render
 * only, as the plain calls use). */
RF_API rf_status rf_worker_render_cached(const rf_render_settings *s, rf_provider *prov,
                                         int worker, rf_cell_cache *cache, rf_image *img,
                                         rf_worker_stats *stats);
RF_API rf_status rf_render_threads_cached(const rf_render_settings *s, rf_provider **provs,
                                          rf_cell_cache **caches, rf_image *img,
                                          rf_worker_stats *per_worker);

/* The unbricked reference: one ray at a time straight over the whole volume
 * (clamped voxel reads, no cells), for the no-seams invariant. Fills every
 * pixel of img. */
RF_API rf_status rf_render_reference(const rf_render_settings *s, const rf_volume *vol,
                                     rf_image *img);

/* The stripe height a render uses: s->stripe, or for 0 (auto) height / (4
 * workers) clamped to 1..8, so that every worker gets several stripes. */
RF_API int rf_render_stripe_height(const rf_render_settings *s);

/* The image rows worker renders: its stripes of rf_render_stripe_height rows, dealt to
 * the workers in turn. Writes them in ascending order to rows (if not NULL;
 * room for s->height) and returns their count. */
RF_API int rf_render_stripe_rows(const rf_render_settings *s, int worker, int32_t *rows);

/* Bytes of engine state per ray of a ray-front phase (the ray, its marking
 * cursor, list link and batch entries), held for each ray that meets the
 * volume (rf_render_frame_rays) of each frame of the phase. For memory
 * budgets (rf-render --memory). */
RF_API uint64_t rf_render_ray_bytes(void);

/* The rays of worker's rows in frame that meet the volume box of grid g and
 * take a sample there: the rays the worker casts (its `rays` counter, frame
 * by frame) and holds state for. -1 for a bad worker or frame. */
RF_API int64_t rf_render_frame_rays(const rf_render_settings *s, const rf_grid *g, int worker,
                                    int frame);
/* The largest rf_render_frame_rays over the workers and frames of s. */
RF_API int64_t rf_render_most_frame_rays(const rf_render_settings *s, const rf_grid *g);

/* Frame groups: phase_of[f] for f < s->frames given the volume's grid;
 * returns the number of phases. Exposed for tests and tools. */
RF_API int rf_render_phases(const rf_render_settings *s, const rf_grid *g, int *phase_of);

#ifdef __cplusplus
}
#endif

#endif
