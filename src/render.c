/* Rendering a worker's share: settings and their defaults, grouping frames
 * into phases, the worker's set-up (grid, home cells, stripes, empty cells)
 * and the dispatch, through the traversal table, to the ray-front
 * (rayfront.c) or a baseline (traverse.c); and rf_render_threads, which runs
 * workers as threads. The traversals use the worker's services (worker.c)
 * and accounting (tally.c), never this file. */
#include <pthread.h>
#include <stdlib.h>

#include "engine.h"

static const char *const traversal_names[RF_TRAVERSAL_COUNT] = {
    [RF_TRAVERSAL_RAYFRONT] = "rayfront",
    [RF_TRAVERSAL_SCANLINE] = "scanline",
    [RF_TRAVERSAL_SPIRAL] = "spiral",
    [RF_TRAVERSAL_HILBERT] = "hilbert",
};

const char *rf_traversal_name(rf_traversal t) {
  return (unsigned)t < RF_TRAVERSAL_COUNT ? traversal_names[t] : NULL;
}

rf_status rf_traversal_parse(const char *name, rf_traversal *out) {
  for (int i = 0; name && i < RF_TRAVERSAL_COUNT; i++)
    if (strcmp(name, traversal_names[i]) == 0) {
      *out = (rf_traversal)i;
      return RF_OK;
    }
  return RF_EINVAL;
}

void rf_render_settings_default(rf_render_settings *s) {
  memset(s, 0, sizeof *s);
  s->width = s->height = 256;
  s->frames = 1;
  rf_camera_default(&s->camera);
  s->rotate = 1.0;
  s->step = 0.5;
  s->skip_empty = 1;
  s->opacity_threshold = 0.99f;
  s->traversal = RF_TRAVERSAL_RAYFRONT;
  s->cache_cells = 64;
  s->stripe = 0; /* auto */
  s->workers = 1;
  s->ray_budget_bytes = 512ull << 20;
  s->seed = 1;
  s->light_azimuth = -60.0; /* up and to the left of the default camera */
  s->light_elevation = 45.0;
}

rf_status rf_render_settings_check(const rf_render_settings *s, char *eb, size_t el) {
  if (!s) return RF_EINVAL;
  if (s->width < 1 || s->height < 1 || s->width > 16384 || s->height > 16384)
    return rf__errf(eb, el, RF_ERANGE, "image size %dx%d outside 1..16384", s->width, s->height);
  if (s->frames < 1 || s->frames > 1000000)
    return rf__errf(eb, el, RF_ERANGE, "frames %d outside 1..1000000", s->frames);
  if (rf_camera_check(&s->camera) != RF_OK)
    return rf__errf(eb, el, RF_ERANGE,
                    "camera out of range (zoom > 0, |elevation| < 90, fov in [%.15g, %.15g))",
                    RF_FOV_MIN, RF_FOV_MAX);
  if (!isfinite(s->rotate)) return rf__errf(eb, el, RF_ERANGE, "rotate is not finite");
  if (!(s->step > 0) || !isfinite(s->step))
    return rf__errf(eb, el, RF_ERANGE, "step must be a positive number");
  if (!s->tf) return rf__errf(eb, el, RF_EINVAL, "no transfer function");
  if (!(s->opacity_threshold > 0.0f) || s->opacity_threshold > 1.0f)
    return rf__errf(eb, el, RF_ERANGE, "opacity threshold must be in (0, 1]");
  if (!rf_traversal_name(s->traversal)) return rf__errf(eb, el, RF_EINVAL, "unknown traversal");
  if ((unsigned)s->fetch_ahead > RF_FETCH_AHEAD_NEVER)
    return rf__errf(eb, el, RF_EINVAL, "unknown fetch-ahead mode %d (0 auto, 1 always, 2 never)",
                    (int)s->fetch_ahead);
  if (s->cache_cells < 1) return rf__errf(eb, el, RF_ERANGE, "cache must hold at least 1 cell");
  if (s->stripe < 0) return rf__errf(eb, el, RF_ERANGE, "stripe must be at least 1 row (0: auto)");
  if (s->workers < 1) return rf__errf(eb, el, RF_ERANGE, "workers must be at least 1");
  if (s->frames_per_phase < 0) return rf__errf(eb, el, RF_ERANGE, "frames per phase < 0");
  if (!isfinite(s->light_azimuth) || !(fabs(s->light_elevation) <= 90.0))
    return rf__errf(eb, el, RF_ERANGE, "light: azimuth finite, elevation in [-90, 90] degrees");
  if (s->shadow_res < 0 || s->shadow_res > 1024)
    return rf__errf(eb, el, RF_ERANGE, "shadow resolution must be 1..1024 voxels (0: default)");
  if (s->shadow_level < 0 || s->shadow_level > RF_SHADOW_LEVEL_MAX)
    return rf__errf(eb, el, RF_ERANGE, "shadow level must be 0..%d", RF_SHADOW_LEVEL_MAX);
  const int R = s->shadow_res > 0 ? s->shadow_res : RF_SHADOW_RES_DEFAULT;
  if (R % (1 << s->shadow_level) != 0)
    return rf__errf(eb, el, RF_EINVAL,
                    "shadow resolution %d is not a multiple of 2^%d, as shadow level %d needs", R,
                    s->shadow_level, s->shadow_level);
  return RF_OK;
}

int rf_shadow_level_for(const int64_t dims[3]) {
  int64_t m = 0;
  for (int a = 0; dims && a < 3; a++)
    if (dims[a] > m) m = dims[a];
  int L = 0;
  while (L < RF_SHADOW_LEVEL_MAX && (m + ((int64_t)1 << L) - 1) >> L > 512) L++;
  return L;
}

/* Auto stripes: at least four per worker where the image is tall enough
 * (at 32 workers and 256 rows the busiest worker took 2.4x the mean samples
 * with 8-row stripes, 1.04x with 2), and no more than 8 rows, today's
 * measured best on two workers in memory. */
int rf_render_stripe_height(const rf_render_settings *s) {
  if (s->stripe > 0) return s->stripe;
  int h = s->workers > 0 ? s->height / (4 * s->workers) : 8;
  return h < 1 ? 1 : h > 8 ? 8 : h;
}

int rf_render_stripe_rows(const rf_render_settings *s, int worker, int32_t *rows) {
  int n = 0;
  const int stripe = rf_render_stripe_height(s);
  for (int y = 0; y < s->height; y++)
    if ((y / stripe) % s->workers == worker) {
      if (rows) rows[n] = y;
      n++;
    }
  return n;
}

/* The rays of each worker in frame f that meet the volume, into n[w]. */
static void frame_rays(const rf_render_settings *s, const rf_grid *g, int f, int64_t *n) {
  rf__ctx x;
  memset(&x, 0, sizeof x);
  x.s = s;
  x.g = *g;
  x.dt = s->step;
  for (int a = 0; a < 3; a++) {
    x.box[a] = (double)g->dims[a] * g->spacing[a];
    x.inv_sp[a] = 1.0 / g->spacing[a];
  }
  rf_camera cam;
  rf__view v;
  rf__raydir rd;
  rf__frame_camera(s, f, &cam);
  rf__view_setup(&v, &cam, g, s->width, s->height);
  const int stripe = rf_render_stripe_height(s);
  for (int w = 0; w < s->workers; w++) n[w] = 0;
  for (int y = 0; y < s->height; y++)
    for (int px = 0; px < s->width; px++) {
      double o[3], d[3];
      rf__view_ray(&v, px, y, o, d);
      if (v.perspective || (y == 0 && px == 0)) rf__ray_dir(&x, d, &rd);
      n[(y / stripe) % s->workers] += rf__ray_hits(&x, o, &rd);
    }
}

int64_t rf_render_frame_rays(const rf_render_settings *s, const rf_grid *g, int worker,
                             int frame) {
  if (!s || !g || worker < 0 || worker >= s->workers || frame < 0 || frame >= s->frames ||
      !(s->step > 0))
    return -1;
  int64_t *n = rf__malloc((size_t)s->workers * sizeof *n);
  if (!n) return -1;
  frame_rays(s, g, frame, n);
  int64_t r = n[worker];
  free(n);
  return r;
}

int64_t rf_render_most_frame_rays(const rf_render_settings *s, const rf_grid *g) {
  if (!s || !g || s->workers < 1 || !(s->step > 0)) return -1;
  int64_t *n = rf__malloc((size_t)s->workers * sizeof *n), most = 0;
  if (!n) return -1;
  for (int f = 0; f < s->frames; f++) {
    frame_rays(s, g, f, n);
    for (int w = 0; w < s->workers; w++) most = n[w] > most ? n[w] : most;
  }
  free(n);
  return most;
}

/* Auto phases: as many frames as the ray budget holds, counting the rays
 * that meet the volume (only they hold state). Counted only when a frame's
 * every pixel would not fit in the budget anyway. */
static int max_frames_per_phase(const rf_render_settings *s, const rf_grid *g) {
  if (s->frames_per_phase > 0) return s->frames_per_phase;
  int most = 0;
  for (int w = 0; w < s->workers && w < s->height; w++) {
    int n = rf_render_stripe_rows(s, w, NULL);
    if (n > most) most = n;
  }
  uint64_t per_frame = (uint64_t)most * (uint64_t)s->width * rf_render_ray_bytes();
  if (per_frame && s->ray_budget_bytes / per_frame < (uint64_t)s->frames) {
    int64_t rays = rf_render_most_frame_rays(s, g);
    if (rays >= 0) per_frame = (uint64_t)rays * rf_render_ray_bytes();
  }
  uint64_t k = per_frame ? s->ray_budget_bytes / per_frame : (uint64_t)s->frames;
  return k < 1 ? 1 : k > (uint64_t)s->frames ? s->frames : (int)k;
}

int rf_render_phases(const rf_render_settings *s, const rf_grid *g, int *phase_of) {
  int K = max_frames_per_phase(s, g), phase = -1, in_phase = 0;
  rf__keyfn prev = {0};
  for (int f = 0; f < s->frames; f++) {
    rf__keyfn kf;
    rf__frame_keyfn(s, g, f, &kf);
    if (f == 0 || in_phase == K || !rf__keyfn_equal(&kf, &prev)) {
      phase++;
      in_phase = 0;
    }
    in_phase++;
    prev = kf;
    phase_of[f] = phase;
  }
  return phase + 1;
}

rf_status rf__ctx_init(rf__ctx *x, const rf_render_settings *s) {
  x->s = s;
  x->dt = s->step;
  x->cell_mask = NULL;
  double diag2 = 0;
  for (int a = 0; a < 3; a++) {
    x->cw[a] = (double)x->g.cell * x->g.spacing[a];
    x->inv_cw[a] = 1.0 / x->cw[a];
    x->inv_sp[a] = 1.0 / x->g.spacing[a];
    x->box[a] = (double)x->g.dims[a] * x->g.spacing[a];
    diag2 += x->box[a] * x->box[a];
  }
  /* Sample indices count steps from a ray's origin: for a perspective view
   * the eye, 0.5 * diag / sin(fov / 2) from the centre. */
  double reach = s->camera.projection == RF_PROJECTION_PERSPECTIVE
                     ? 0.5 * sqrt(diag2) / sin(0.5 * s->camera.fov * (3.14159265358979323846 / 180.0)) + sqrt(diag2)
                     : 0.0;
  if (2.5 * sqrt(diag2) * (double)s->camera.zoom / s->step > 2.0e9 ||
      5.0 * sqrt(diag2) / s->step > 2.0e9 || reach / s->step > 2.0e9)
    return RF_ERANGE; /* sample indices would overflow */
  x->tf_tab = rf_tf_table(s->tf);
  rf_tf_scale(s->tf, &x->tf_lo, &x->tf_inv);
  x->grad = NULL;
  x->light_ka = 0.25f;
  x->light_kd = 0.75f;
  x->light_ks = 0.35f;
  x->light_shine = 24.0f;
  x->kern = rf__kernel_select(NULL); /* RF_KERNEL or the best the CPU has */
  if (!x->tf_tab) return RF_EINVAL;
  return rf__light_setup(x, s);
}

static rf_status ctx_init(rf__worker *w, const rf_render_settings *s) {
  rf_status st = rf__prov_describe(w->prov, &w->x.g);
  if (st == RF_OK) st = rf__prov_cell_type(w->prov, &w->ct);
  return st != RF_OK ? st : rf__ctx_init(&w->x, s);
}

static rf_status cells_init(rf__worker *w) {
  rf__ctx *x = &w->x;
  int64_t n = x->g.cells_total;
  w->home = rf__malloc((size_t)n);
  if (!w->home) return RF_ENOMEM;
  for (int64_t c = 0; c < n; c++) {
    w->home[c] = rf__prov_is_home(w->prov, c) != 0;
    w->remote_cells += !w->home[c];
  }
  /* The shaded lanes' gradient field (not for huge cells: 12 bytes a voxel) */
  if (x->s->shading && x->g.cell_dim <= 68) {
    x->grad = rf__malloc(3 * x->g.cell_values * sizeof *x->grad);
    if (!x->grad) return RF_ENOMEM;
  }
  if (!x->s->skip_empty) return RF_OK;
  float *lo = rf__malloc((size_t)n * sizeof *lo), *hi = rf__malloc((size_t)n * sizeof *hi);
  /* and inside a cell, in the cells whose range may hold empty blocks
   * (docs/design.md, "Skipping inside a cell") */
  x->empty = rf__malloc((size_t)n);
  x->mixed = rf__malloc((size_t)n);
  rf_status s = lo && hi && x->empty && x->mixed
                    ? rf__prov_cell_ranges(w->prov, lo, hi)
                    : RF_ENOMEM;
  if (s == RF_ENOTSUP) { /* no ranges: nothing can be skipped */
    free(x->empty);
    free(x->mixed);
    x->empty = x->mixed = NULL;
    s = RF_OK;
  } else if (s == RF_OK) {
    for (int64_t c = 0; c < n; c++) {
      x->empty[c] = (uint8_t)rf_tf_range_is_empty(x->s->tf, lo[c], hi[c]);
      x->mixed[c] = !x->empty[c] && rf__tf_range_may_hold_empty(x->s->tf, lo[c], hi[c]);
      w->st->skipped_cells += x->empty[c];
    }
  }
  free(lo);
  free(hi);
  return s;
}

/* The traversals, by rf_traversal: each runs every frame of the render at
 * one worker (its own phases and state). */
static rf_status (*const traversal_run[RF_TRAVERSAL_COUNT])(rf__worker *w,
                                                            const int *phase_of) = {
    [RF_TRAVERSAL_RAYFRONT] = rf__rayfront_run,
    [RF_TRAVERSAL_SCANLINE] = rf__baseline_run,
    [RF_TRAVERSAL_SPIRAL] = rf__baseline_run,
    [RF_TRAVERSAL_HILBERT] = rf__baseline_run,
};

static rf_status worker_render(const rf_render_settings *s, rf_provider *prov, int worker,
                               rf_cell_cache *cache, rf_image *img, rf_worker_stats *stats,
                               rf__phase_sync *psync, rf__light_share *lshare,
                               rf__block_share *bshare);

rf_status rf_worker_render_cached(const rf_render_settings *s, rf_provider *prov, int worker,
                                  rf_cell_cache *cache, rf_image *img, rf_worker_stats *stats) {
  return worker_render(s, prov, worker, cache, img, stats, NULL, NULL, NULL);
}

static rf_status worker_render(const rf_render_settings *s, rf_provider *prov, int worker,
                               rf_cell_cache *cache, rf_image *img, rf_worker_stats *stats,
                               rf__phase_sync *psync, rf__light_share *lshare,
                               rf__block_share *bshare) {
  rf__worker w;
  rf__held own;
  int *phase_of = NULL;
  rf__lgrid *lgrid = NULL;
  if (!s || !prov || !img || !stats || worker < 0 || worker >= s->workers) return RF_EINVAL;
  memset(stats, 0, sizeof *stats);
  rf_status st = rf_render_settings_check(s, NULL, 0);
  if (st != RF_OK) return st;
  if (rf_image_width(img) != s->width || rf_image_height(img) != s->height ||
      rf_image_frames(img) != s->frames)
    return RF_EINVAL;
  double t0 = rf__now();
  memset(&w, 0, sizeof w);
  w.prov = prov;
  w.worker = worker;
  w.img = img;
  w.st = stats;
  w.px_frame = -1;
  w.t0 = t0;
  memset(&own, 0, sizeof own);
  w.held = cache ? rf__cell_cache_held(cache) : &own;
  w.psync = psync;
  w.lshare = lshare;
  w.bshare = bshare;
  st = ctx_init(&w, s);
  if (st == RF_OK) st = cells_init(&w);
  if (st == RF_OK) st = rf__tally_init(&w.tally, w.x.g.cells_total);
  w.nrows = rf_render_stripe_rows(s, worker, NULL);
  w.rows = rf__malloc(((size_t)w.nrows + 1) * sizeof *w.rows);
  phase_of = rf__malloc((size_t)s->frames * sizeof *phase_of);
  if (st == RF_OK && (!w.rows || !phase_of)) st = RF_ENOMEM;
  if (st == RF_OK) {
    rf_render_stripe_rows(s, worker, w.rows);
    w.progress_total = (uint64_t)s->frames * (uint64_t)w.nrows * (uint64_t)s->width;
    stats->phases = (uint64_t)rf_render_phases(s, &w.x.g, phase_of);
    /* one light sweep serves every frame (or none: the cache's grid) */
    st = rf__light_run(&w, cache ? rf__cell_cache_light(cache) : NULL, &lgrid);
    if (st == RF_OK && s->shadows && s->traversal != RF_TRAVERSAL_RAYFRONT) {
      /* the baselines keep their own LRU: the light's cells go first */
      rf__held_flush(w.held);
      for (int i = 0; i < w.held->C; i++) {
        free(w.held->buf[i]);
        w.held->buf[i] = NULL;
      }
      w.slots_in_use = 0;
    }
    if (st == RF_OK) st = traversal_run[s->traversal](&w, phase_of);
  }
  if (st == RF_OK) st = rf__prov_finish(prov);
  rf_provider_counters pc;
  if (st == RF_OK) st = rf__prov_counters(prov, &pc);
  if (st == RF_OK) {
    stats->decompressions = pc.decompressions;
    stats->bytes_read = pc.bytes_read;
    stats->read_calls = pc.read_calls;
    stats->messages = pc.messages;
    stats->bytes_sent = pc.bytes_sent;
    stats->peak_cache_bytes =
        w.peak_slots * w.x.g.cell_values * rf_dtype_size(w.ct) + pc.extra_bytes;
  }
  stats->stall_s = w.stall_s;
  stats->render_s = rf__now() - t0;
  if (st != RF_OK) rf__held_flush(w.held); /* a failed render keeps nothing */
  rf__held_free(&own);
  rf__tally_free(&w.tally);
  free(w.home);
  free(w.x.empty);
  free(w.x.mixed);
  free(w.x.grad);
  rf__lgrid_unref(lgrid);
  free(w.x.half);
  free(w.rows);
  free(phase_of);
  return st;
}

rf_status rf_worker_render(const rf_render_settings *s, rf_provider *prov, int worker,
                           rf_image *img, rf_worker_stats *stats) {
  return worker_render(s, prov, worker, NULL, img, stats, NULL, NULL, NULL);
}

/* ---- threads ---- */

typedef struct job {
  const rf_render_settings *s;
  rf_provider *prov;
  rf_cell_cache *cache;
  int worker;
  rf_image *img;
  rf_worker_stats *st;
  rf_status status;
  rf__phase_sync *psync;
  rf__light_share *lshare;
  rf__block_share *bshare;
} job;

static void *job_main(void *arg) {
  job *j = arg;
  j->status =
      worker_render(j->s, j->prov, j->worker, j->cache, j->img, j->st, j->psync, j->lshare,
                    j->bshare);
  if (j->status != RF_OK && j->psync) rf__phase_sync_fail(j->psync); /* release the others */
  if (j->status != RF_OK && j->lshare) rf__light_share_fail(j->lshare);
  return NULL;
}

rf_status rf_render_threads(const rf_render_settings *s, rf_provider **provs, rf_image *img,
                            rf_worker_stats *per_worker) {
  return rf_render_threads_cached(s, provs, NULL, img, per_worker);
}

rf_status rf_render_threads_cached(const rf_render_settings *s, rf_provider **provs,
                                   rf_cell_cache **caches, rf_image *img,
                                   rf_worker_stats *per_worker) {
  return rf__render_threads(s, provs, caches, NULL, img, per_worker);
}

rf_status rf__render_threads(const rf_render_settings *s, rf_provider **provs,
                             rf_cell_cache **caches, rf__block_share *kept, rf_image *img,
                             rf_worker_stats *per_worker) {
  if (!s || !provs || !img || !per_worker || s->workers < 1) return RF_EINVAL;
  int n = s->workers, started = 0;
  rf__phase_sync psync = {0};
  rf__light_share lshare = {0};
  rf__block_share own = {0}, *bshare = kept ? kept : &own;
  job *jobs = rf__calloc((size_t)n, sizeof *jobs);
  pthread_t *th = rf__calloc((size_t)n, sizeof *th);
  rf_status st = jobs && th ? RF_OK : RF_ENOMEM;
  if (st == RF_OK && s->on_phase && s->frames >= 1) st = rf__phase_sync_init(&psync, s);
  /* the workers split one light sweep (docs/design.md, "The light sweep") */
  const int share = s->shadows && n > 1;
  if (st == RF_OK && share) st = rf__light_share_init(&lshare, n);
  /* and one table of block masks (docs/design.md, "Skipping inside a cell"):
   * the render's own, or the one the caller keeps between renders */
  const int masks = (n > 1 || kept) && s->skip_empty;
  if (st == RF_OK && masks && !kept) st = rf__block_share_init(&own);
  for (int i = 0; st == RF_OK && i < n; i++) {
    jobs[i] = (job){s,
                    provs[i],
                    caches ? caches[i] : NULL,
                    i,
                    img,
                    &per_worker[i],
                    RF_OK,
                    s->on_phase ? &psync : NULL,
                    share ? &lshare : NULL,
                    masks ? bshare : NULL};
    if (pthread_create(&th[i], NULL, job_main, &jobs[i]) != 0) st = RF_ETHREAD;
    else started++;
  }
  if (st != RF_OK && s->on_phase && psync.done) rf__phase_sync_fail(&psync);
  if (st != RF_OK && share && lshare.live) rf__light_share_fail(&lshare);
  for (int i = 0; i < started; i++) {
    pthread_join(th[i], NULL);
    if (st == RF_OK || (st == RF_EABORT && jobs[i].status != RF_OK)) st = jobs[i].status;
  }
  rf__phase_sync_free(&psync);
  rf__light_share_free(&lshare);
  rf__block_share_free(&own);
  free(jobs);
  free(th);
  return st;
}
