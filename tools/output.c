/* What rf-render makes of a render, whatever the provider: the checks of
 * the outputs before anything is read or written, the memory plan, the
 * transfer function (spec, range, step), the progress bar, the wave images
 * and the frames of each finished phase (the engine's hooks, called from
 * worker threads, hence atomics, a lock and a barrier), the stats JSON and
 * the summary line.
 *
 * Each file is complete or absent: written under a temporary name and
 * renamed (a device or FIFO is written in place). A failed run keeps the
 * frames it completed and removes the wave images it created; it never
 * removes a file that was there before it.
 */
#include "output.h"

#include <errno.h>
#include <math.h>
#include <signal.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#include "paths.h"

#define PATH_LEN 4096
#define BAR_WIDTH 40

double rf_out_now(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

int rf_out_fail(const char *fmt, ...) {
  char line[2048];
  va_list ap;
  va_start(ap, fmt);
  vsnprintf(line, sizeof line, fmt, ap);
  va_end(ap);
  rf_tool_print(stderr, "rf-render", line);
  return 1;
}

/* ---- outputs, before the run ---- */

static void frame_path(const rf_render_opts *o, int f, char *path);

typedef struct out_id {
  rf_tool_id id;
  int frame; /* -1: the stats file */
} out_id;

static int id_cmp(const void *pa, const void *pb) {
  const out_id *a = pa, *b = pb;
  if (a->id.dev != b->id.dev) return a->id.dev < b->id.dev ? -1 : 1;
  if (a->id.ino != b->id.ino) return a->id.ino < b->id.ino ? -1 : 1;
  if (a->id.known != b->id.known) return a->id.known - b->id.known;
  if (!a->id.named || !b->id.named) return a->id.named - b->id.named;
  int c = strcmp(a->id.name, b->id.name);
  return c ? c : a->frame - b->frame;
}

static int check_one(const char *opt, const char *path, const rf_tool_id *vol) {
  char e[1024];
  if (rf_output_check(path, e, sizeof e) != RF_OK) return rf_out_fail("--%s: %s", opt, e);
  rf_tool_id id;
  rf_tool_path_id(path, &id);
  if (rf_tool_same_id(&id, vol))
    return rf_out_fail("--%s: %s: is the input volume; not written over", opt, path);
  return 0;
}

int rf_out_check_outputs(const rf_render_opts *o) {
  char path[PATH_LEN];
  rf_tool_id vol;
  int frames = o->output ? o->settings.frames : 0, rc = 0;
  rf_tool_path_id(o->volume, &vol);
  if (vol.named) vol.known = 0; /* no volume there: the reader will say so */
  out_id *ids = calloc((size_t)frames + 1, sizeof *ids);
  if (!ids) return rf_out_fail("out of memory");
  int n = 0;
  for (int f = 0; f < frames && rc == 0; f++) {
    frame_path(o, f, path);
    if ((rc = check_one("output", path, &vol)) != 0) break;
    rf_tool_path_id(path, &ids[n].id);
    ids[n++].frame = f;
  }
  if (rc == 0 && o->stats) {
    rc = check_one("stats", o->stats, &vol);
    rf_tool_path_id(o->stats, &ids[n].id);
    ids[n++].frame = -1;
  }
  if (rc == 0 && o->wave) {
    snprintf(path, sizeof path, o->wave, 0);
    rc = check_one("wave", path, &vol);
  }
  /* Two outputs that are one file: the second would replace the first. */
  if (rc == 0) {
    qsort(ids, (size_t)n, sizeof *ids, id_cmp);
    for (int i = 1; i < n && rc == 0; i++) {
      if (!rf_tool_same_id(&ids[i - 1].id, &ids[i].id)) continue;
      int a = ids[i - 1].frame, b = ids[i].frame;
      if (a > b) a ^= b, b ^= a, a ^= b;
      if (a < 0) {
        frame_path(o, b, path);
        rc = rf_out_fail("--stats: %s: is the same file as --output %s; not written over", o->stats,
                         path);
      } else {
        frame_path(o, b, path);
        rc = rf_out_fail("--output: %s: frames %d and %d are the same file", path, a, b);
      }
    }
  }
  free(ids);
  return rc;
}

/* ---- memory ---- */

static void human(uint64_t b, char *buf, size_t n) {
  static const char *const unit[] = {"bytes", "KiB", "MiB", "GiB", "TiB", "PiB"};
  double v = (double)b;
  int u = 0;
  while (v >= 1024 && u < 5) v /= 1024, u++;
  if (u == 0) snprintf(buf, n, "%llu bytes", (unsigned long long)b);
  else snprintf(buf, n, "%.1f %s", v, unit[u]);
}

uint64_t rf_out_default_memory(void) {
  long pages = sysconf(_SC_PHYS_PAGES), page = sysconf(_SC_PAGESIZE);
  if (pages <= 0 || page <= 0) return 4ull << 30;
  return (uint64_t)pages * (uint64_t)page / 2;
}

/* Bytes for a phase of k frames: every local worker's slots and rays, and the
 * frames held (two phases of a streamed image, else all), and with shadows
 * the light grid (one per process) and each worker's light-sweep slots. */
typedef struct mem_plan {
  uint64_t slots, rays_per_frame, fixed, frame_bytes, light_grid, light_slots;
  int workers, frames, streamed;
} mem_plan;

static uint64_t mem_need(const mem_plan *m, int k) {
  uint64_t held = m->streamed ? (uint64_t)(2 * k < m->frames ? 2 * k : m->frames) : (uint64_t)m->frames;
  double need = (double)m->workers * ((double)m->slots + (double)m->light_slots + (double)m->fixed +
                                      (double)k * (double)m->rays_per_frame) +
                (double)held * (double)m->frame_bytes + (double)m->light_grid;
  return need > 1.8e19 ? UINT64_MAX : (uint64_t)need;
}

/* With shadows: the light grid's nodes (level L's dims, a node every
 * R / 2^L of its voxels; 4 bytes a node at the peak of the combine) and the
 * cells of level L, which the light sweep's own slots hold. */
static void light_plan(const rf_render_settings *s, const rf_grid *g, mem_plan *m) {
  if (!s->shadows) return;
  const int L = s->shadow_level, E = g->cell;
  const int64_t r = (s->shadow_res > 0 ? s->shadow_res : RF_SHADOW_RES_DEFAULT) >> L;
  double nodes = 1, cells = 1;
  for (int a = 0; a < 3; a++) {
    const int64_t d = (g->dims[a] + ((int64_t)1 << L) - 1) >> L;
    nodes *= (double)((d - 1 + r - 1) / r + 1);
    cells *= (double)((d + E - 1) / E);
  }
  const double slots = (double)s->cache_cells < cells ? (double)s->cache_cells : cells;
  m->light_grid = nodes * 4 > 1.8e19 ? UINT64_MAX : (uint64_t)(nodes * 4);
  m->light_slots = (uint64_t)(slots * (double)g->cell_values * sizeof(float));
}

int rf_out_plan_memory(const rf_render_opts *o, rf_render_settings *s, const rf_grid *g,
                       int local_workers, int streamed, uint64_t limit) {
  mem_plan m = {0};
  light_plan(s, g, &m);
  uint64_t slots = (uint64_t)s->cache_cells < (uint64_t)g->cells_total ? (uint64_t)s->cache_cells
                                                                        : (uint64_t)g->cells_total;
  int rows = 0;
  for (int w = 0; w < s->workers && w < s->height; w++) {
    int n = rf_render_stripe_rows(s, w, NULL);
    rows = n > rows ? n : rows;
  }
  m.slots = slots * (uint64_t)g->cell_values * sizeof(float);
  m.workers = local_workers;
  m.frames = s->frames;
  m.streamed = streamed;
  m.frame_bytes = (uint64_t)s->width * (uint64_t)s->height * 4 * sizeof(float);
  if (s->traversal == RF_TRAVERSAL_RAYFRONT)
    m.rays_per_frame = (uint64_t)rows * (uint64_t)s->width * rf_render_ray_bytes();
  else /* one ray at a time, through a pixel order of the whole screen */
    m.fixed = (uint64_t)s->width * (uint64_t)s->height * sizeof(int32_t);
  int k = s->frames_per_phase;
  if (k <= 0) { /* auto: the longest phase the engine would make */
    int *phase_of = malloc((size_t)s->frames * sizeof *phase_of);
    if (!phase_of) return rf_out_fail("out of memory");
    int np = rf_render_phases(s, g, phase_of), run = 0;
    k = 1;
    for (int f = 0; f < s->frames; f++) {
      run = f > 0 && phase_of[f] == phase_of[f - 1] ? run + 1 : 1;
      k = run > k ? run : k;
    }
    (void)np;
    free(phase_of);
  }
  if (mem_need(&m, k) <= limit) return 0;
  /* Only the rays that meet the volume hold state: count them (every pixel
   * above was an upper bound, cheap to check first). */
  if (s->traversal == RF_TRAVERSAL_RAYFRONT) {
    int64_t rays = rf_render_most_frame_rays(s, g);
    if (rays >= 0) m.rays_per_frame = (uint64_t)rays * rf_render_ray_bytes();
    if (mem_need(&m, k) <= limit) return 0;
  }
  if (s->frames_per_phase <= 0) {
    int lo = 1, hi = k - 1; /* the most frames per phase that fit */
    while (lo < hi) {
      int mid = lo + (hi - lo + 1) / 2;
      if (mem_need(&m, mid) <= limit) lo = mid;
      else hi = mid - 1;
    }
    if (k > 1 && mem_need(&m, lo) <= limit) {
      s->frames_per_phase = lo;
      return 0;
    }
    k = 1;
  }
  char need[32], lim[32], slot[32], ray[32], frame[32], light[160] = "";
  if (s->shadows) {
    char gb[32], sb[32];
    human(m.light_grid, gb, sizeof gb);
    human(m.light_slots, sb, sizeof sb);
    snprintf(light, sizeof light, " + the light grid of %s and %s of light slots a worker", gb,
             sb);
  }
  human(mem_need(&m, k), need, sizeof need);
  human(limit, lim, sizeof lim);
  human((uint64_t)g->cell_values * sizeof(float), slot, sizeof slot);
  human(m.rays_per_frame * (uint64_t)k + m.fixed, ray, sizeof ray);
  human(m.frame_bytes, frame, sizeof frame);
  uint64_t held = streamed ? (uint64_t)(2 * k < s->frames ? 2 * k : s->frames) : (uint64_t)s->frames;
  return rf_out_fail("--memory: the render needs %s (%d worker%s x (%llu cache slot%s of %s + rays "
                     "%s) + %llu frame%s of %s%s), more than %s%s; lower --cache, --workers%s or "
                     "--size%s, or raise --memory",
                     need, local_workers, local_workers == 1 ? "" : "s", (unsigned long long)slots,
                     slots == 1 ? "" : "s", slot, ray, (unsigned long long)held,
                     held == 1 ? "" : "s", frame, light, lim,
                     o->memory ? " allowed" : ", the default (half the RAM)",
                     s->frames_per_phase > 0 ? ", --frames-per-phase" : "",
                     s->shadows ? ", raise --shadow-res or --shadow-level" : "");
}

/* ---- transfer function ---- */

int rf_out_tf(const rf_render_opts *o, const rf_grid *g, double dmin, double dmax, rf_tf **out) {
  char e[1024];
  rf_tf *tf = NULL;
  double lo = dmin, hi = dmax > dmin ? dmax : dmin + 1;
  /* The engine's sample indices along a ray must stay below 2e9. */
  double diag2 = 0;
  for (int a = 0; a < 3; a++) diag2 += pow((double)g->dims[a] * g->spacing[a], 2);
  double reach = sqrt(diag2) * fmax(2.5 * o->settings.camera.zoom, 5.0);
  if (reach / o->settings.step > 2.0e9)
    return rf_out_fail("--step: %g is too small for this volume%s: a ray would take more than 2e9 "
                       "samples (want --step >= %.3g)",
                       o->settings.step, o->settings.camera.zoom > 2 ? " at this zoom" : "",
                       reach / 2.0e9 * (1 + 1e-9));
  if (rf_tf_parse(o->tf_spec, &tf, e, sizeof e) != RF_OK) return rf_out_fail("--tf: %s", e);
  if (o->have_range) {
    lo = o->range[0];
    hi = o->range[1];
  }
  if (o->have_range || !rf_tf_range_is_set(tf)) {
    if (rf_tf_set_range(tf, lo, hi) != RF_OK) {
      rf_tf_close(&tf);
      return rf_out_fail("%s: value range [%g, %g] does not fit the transfer function",
                         o->have_range ? "--range" : o->volume, lo, hi);
    }
  }
  if (rf_tf_prepare(tf, o->settings.step) != RF_OK) {
    rf_tf_close(&tf);
    return rf_out_fail("--step: %g is not a valid sample step", o->settings.step);
  }
  *out = tf;
  return 0;
}

/* ---- progress bar ---- */

static void progress_draw(int permille) {
  char bar[BAR_WIDTH + 1];
  int fill = permille * BAR_WIDTH / 1000;
  for (int i = 0; i < BAR_WIDTH; i++) bar[i] = i < fill ? '#' : '-';
  bar[BAR_WIDTH] = '\0';
  fprintf(stderr, "\rrf-render: [%s] %3d%%", bar, permille / 10);
  fflush(stderr);
}

static void on_progress(void *user, int worker, uint64_t done, uint64_t total) {
  rf_out_hooks *h = user;
  uint64_t d = 0, t = 0;
  if (worker < 0 || worker >= h->workers) return;
  atomic_store_explicit(&h->total[worker], total, memory_order_relaxed);
  atomic_store_explicit(&h->done[worker], done, memory_order_relaxed);
  for (int w = 0; w < h->workers; w++) {
    d += atomic_load_explicit(&h->done[w], memory_order_relaxed);
    t += atomic_load_explicit(&h->total[w], memory_order_relaxed);
  }
  int permille = t ? (int)((double)d / (double)t * 1000.0) : 0;
  permille = permille > 1000 ? 1000 : permille;
  /* Whoever holds the lock draws; the others need not wait for a redraw. */
  if (pthread_mutex_trylock(&h->draw_lock) != 0) return;
  if (permille != h->drawn) {
    h->drawn = permille;
    progress_draw(permille);
  }
  pthread_mutex_unlock(&h->draw_lock);
}

/* ---- wave images ---- */

/* The wave images this run created (not those that replaced a file), for
 * removal when the run fails or is killed: a list pushed with CAS and read
 * by a signal handler. */
typedef struct wave_file {
  struct wave_file *next;
  char path[];
} wave_file;
static _Atomic(wave_file *) waves_created;
/* rf_out_wave_cleanup sets dying first, then waits until no wave image is
 * being written (its writer blocks signals meanwhile, so the handler never
 * waits for its own thread), then removes the listed ones. */
static atomic_int waves_dying, waves_writing;

int rf_out_wave_write(const rf_image *img, int frame, const char *path) {
  char e[1024];
  struct stat sb;
  int existed = lstat(path, &sb) == 0;
  wave_file *node = existed ? NULL : malloc(sizeof *node + strlen(path) + 1);
  if (node) { /* listed before it exists: a signal during the write finds it */
    strcpy(node->path, path);
    node->next = atomic_load(&waves_created);
    while (!atomic_compare_exchange_weak(&waves_created, &node->next, node)) {}
  }
  sigset_t all, old;
  sigfillset(&all);
  pthread_sigmask(SIG_BLOCK, &all, &old);
  atomic_fetch_add(&waves_writing, 1);
  rf_status st = atomic_load(&waves_dying) ? RF_EABORT
                                            : rf_image_write_png(img, frame, path, e, sizeof e);
  atomic_fetch_sub(&waves_writing, 1);
  pthread_sigmask(SIG_SETMASK, &old, NULL);
  if (st == RF_EABORT) return 1; /* the process is ending */
  if (st != RF_OK) return rf_out_fail("--wave: %s", e);
  return 0;
}

void rf_out_wave_cleanup(void) {
  atomic_store(&waves_dying, 1);
  while (atomic_load(&waves_writing) > 0) {}
  for (wave_file *w = atomic_load(&waves_created); w; w = w->next) (void)unlink(w->path);
}

/* Every local worker meets here after each layer; between the first two
 * barriers the writer saves the partial image while the others wait, so it
 * reads a frame nobody writes. Every call waits at all three barriers, so the
 * counts always match. The failure flag is set only before the first barrier
 * (a worker that failed on its own calls with layer -1) or between the first
 * two (a write error), and read between the last two, so every worker sees
 * the same answer for the round and all abort together: a worker can set it
 * for the next round only after everyone has read it for this one. */
static int on_layer(void *user, int worker, int phase, int first_frame, int layer, int layers) {
  rf_out_hooks *h = user;
  (void)phase, (void)layers;
  if (layer < 0) atomic_store(&h->wave_failed, 1);
  pthread_barrier_wait(&h->barrier);
  if (worker == h->wave_writer && !atomic_load(&h->wave_failed)) {
    char path[PATH_LEN];
    snprintf(path, sizeof path, h->o->wave, h->wave_serial++);
    if (rf_out_wave_write(h->img, first_frame, path) != 0) atomic_store(&h->wave_failed, 1);
  }
  pthread_barrier_wait(&h->barrier);
  int failed = atomic_load(&h->wave_failed);
  pthread_barrier_wait(&h->barrier);
  return failed ? 1 : 0;
}

/* ---- frames, phase by phase ---- */

/* The frame writer: each frame once complete, in order, then freed. A
 * failed write stops it (its one line said); the next on_phase then stops
 * the render, and the frames already written stay. */
static void *frame_writer(void *arg) {
  rf_out_hooks *h = arg;
  char path[PATH_LEN], e[1024];
  pthread_mutex_lock(&h->wlock);
  for (;;) {
    while (h->frames_written == h->announced && !h->no_more) pthread_cond_wait(&h->wcond, &h->wlock);
    if (h->frames_written == h->announced || atomic_load(&h->frames_failed)) break;
    const int f = h->frames_written;
    pthread_mutex_unlock(&h->wlock);
    frame_path(h->o, f, path);
    const rf_status st = rf_image_write_png(h->img, f, path, e, sizeof e);
    if (st != RF_OK) {
      rf_out_fail("--output: %s", e);
      atomic_store(&h->frames_failed, 1);
    } else {
      rf_image_release_frames(h->img, f, 1);
    }
    pthread_mutex_lock(&h->wlock);
    if (st == RF_OK) h->frames_written++;
    pthread_cond_broadcast(&h->wcond);
    if (st != RF_OK) break;
  }
  pthread_mutex_unlock(&h->wlock);
  return NULL;
}

/* Every worker has finished the phase: hand its frames to the writer, once
 * the phases before it are written (so at most one phase waits). 1 once a
 * write failed: the render stops. */
static int on_phase(void *user, int phase, int first_frame, int frames) {
  rf_out_hooks *h = user;
  (void)phase;
  pthread_mutex_lock(&h->wlock);
  while (h->frames_written < first_frame && !atomic_load(&h->frames_failed))
    pthread_cond_wait(&h->wcond, &h->wlock);
  h->announced = first_frame + frames;
  pthread_cond_broadcast(&h->wcond);
  pthread_mutex_unlock(&h->wlock);
  return atomic_load(&h->frames_failed) ? 1 : 0;
}

/* --no-output: a finished phase's frames are not wanted, so their memory
 * goes back to the image for the next phases (rf_image_release_frames):
 * a benchmark of many frames holds two, like a renderer drawing into the
 * same buffer, instead of every frame in fresh pages. */
static int drop_phase(void *user, int phase, int first_frame, int frames) {
  rf_out_hooks *h = user;
  (void)phase;
  rf_image_release_frames(h->img, first_frame, frames);
  return 0;
}

int rf_out_hooks_init(rf_out_hooks *h, const rf_render_opts *o, rf_render_settings *s,
                      rf_image *img, int local_workers, int wave_writer) {
  memset(h, 0, sizeof *h);
  h->o = o;
  h->img = img;
  h->drawn = -1;
  h->wave_writer = wave_writer;
  atomic_init(&h->wave_failed, 0);
  atomic_init(&h->frames_failed, 0);
  s->user = h;
  if (!o->output && wave_writer >= 0) /* threads, nothing to write: each phase's frames dropped */
    s->on_phase = drop_phase;
  if (o->output && wave_writer >= 0) { /* threads: frames per phase */
    if (pthread_mutex_init(&h->wlock, NULL) != 0) goto fail;
    if (pthread_cond_init(&h->wcond, NULL) != 0) {
      pthread_mutex_destroy(&h->wlock);
      goto fail;
    }
    if (pthread_create(&h->writer, NULL, frame_writer, h) != 0) {
      pthread_cond_destroy(&h->wcond);
      pthread_mutex_destroy(&h->wlock);
      goto fail;
    }
    h->have_writer = 1;
    s->on_phase = on_phase;
  }
  if (o->progress) {
    h->workers = s->workers;
    h->done = calloc((size_t)s->workers, sizeof *h->done);
    h->total = calloc((size_t)s->workers, sizeof *h->total);
    if (!h->done || !h->total || pthread_mutex_init(&h->draw_lock, NULL) != 0) goto fail;
    h->have_lock = 1;
    s->on_progress = on_progress;
  }
  if (o->wave) {
    if (pthread_barrier_init(&h->barrier, NULL, (unsigned)local_workers) != 0) goto fail;
    h->have_barrier = 1;
    s->on_layer = on_layer;
  }
  return 0;
fail:
  (void)rf_out_hooks_finish(h);
  return rf_out_fail("cannot set up the progress or wave hooks");
}

int rf_out_hooks_finish(rf_out_hooks *h) {
  if (h->have_writer) { /* the frames announced are written, then it ends */
    pthread_mutex_lock(&h->wlock);
    h->no_more = 1;
    pthread_cond_broadcast(&h->wcond);
    pthread_mutex_unlock(&h->wlock);
    pthread_join(h->writer, NULL);
    pthread_cond_destroy(&h->wcond);
    pthread_mutex_destroy(&h->wlock);
    h->have_writer = 0;
  }
  if (h->have_lock) {
    if (h->drawn >= 0) fprintf(stderr, "\r%*s\r", BAR_WIDTH + 20, "");
    pthread_mutex_destroy(&h->draw_lock);
  }
  if (h->have_barrier) pthread_barrier_destroy(&h->barrier);
  free((void *)h->done);
  free((void *)h->total);
  h->done = h->total = NULL;
  h->have_lock = h->have_barrier = 0;
  return atomic_load(&h->wave_failed) || atomic_load(&h->frames_failed) ? 1 : 0;
}

/* ---- results ---- */

int rf_out_render_threads(const rf_render_opts *o, rf_render_settings *s, const rf_tf *tf,
                          rf_provider **provs, int workers, rf_image **img,
                          rf_worker_stats *stats, rf_status *status) {
  char e[1024] = "";
  rf_out_hooks hooks;
  /* Frames are written as their phase completes and freed (on_phase), or
   * with --no-output only freed. */
  rf_status st = rf_image_create_streamed(img, s->width, s->height, s->frames);
  if (st != RF_OK)
    return rf_out_fail("image %dx%d x %d frames: %s", s->width, s->height, s->frames,
                       rf_strerror(st));
  s->tf = tf;
  st = rf_render_settings_check(s, e, sizeof e);
  if (st != RF_OK) return rf_out_fail("%s", e[0] ? e : rf_strerror(st));
  if (rf_out_hooks_init(&hooks, o, s, *img, workers, 0) != 0) return 1;
  st = rf_render_threads(s, provs, *img, stats);
  int reported = rf_out_hooks_finish(&hooks); /* the writer's last frames */
  if (st == RF_OK && reported) st = RF_EABORT; /* a frame was not written (its line said) */
  if (st == RF_OK && o->output && hooks.frames_written != s->frames)
    st = RF_EABORT; /* cannot happen: every phase reaches the hook */
  *status = st;
  return st == RF_OK ? 0 : reported ? 1 : -1;
}

void rf_out_run_info(rf_run_info *run, const rf_render_opts *o, const rf_grid *g) {
  const char *t = rf_traversal_name(o->settings.traversal);
  memset(run, 0, sizeof *run);
  run->provider = o->provider;
  run->traversal = t ? t : "unknown";
  run->workers = o->settings.workers;
  run->frames = o->settings.frames;
  run->cache_cells = o->settings.cache_cells;
  run->cell = g->cell;
  run->cells_total = g->cells_total;
  run->width = o->settings.width;
  run->height = o->settings.height;
  run->level = o->hints.level;
  run->shadow_res = o->settings.shadow_res > 0 ? o->settings.shadow_res : RF_SHADOW_RES_DEFAULT;
  run->shadow_level = o->settings.shadow_level;
}

static void frame_path(const rf_render_opts *o, int f, char *path) {
  /* The pattern was validated by args.c: at most one %d-style conversion. */
  snprintf(path, PATH_LEN, o->output, f);
}

static int write_frames(const rf_render_opts *o, const rf_image *img, int *written) {
  char path[PATH_LEN], e[1024];
  for (*written = 0; *written < rf_image_frames(img); ++*written) {
    frame_path(o, *written, path);
    if (rf_image_write_png(img, *written, path, e, sizeof e) != RF_OK)
      return rf_out_fail("--output: %s", e);
  }
  return 0;
}

static void summary(const rf_render_opts *o, const rf_worker_stats *pw, int workers) {
  double render_s = 0, samples = 0;
  int frames = o->settings.frames;
  for (int w = 0; w < workers; w++) {
    render_s = pw[w].render_s > render_s ? pw[w].render_s : render_s;
    samples += (double)pw[w].samples;
  }
  double ms = render_s > 0 ? samples / render_s / 1e6 : 0;
  printf("rf-render: %d frame%s -> %s%s%s (%.2f s, %.1f Msamples/s)\n", frames,
         frames == 1 ? "" : "s", o->output ? o->output : "(not written)",
         o->stats ? ", stats -> " : "", o->stats ? o->stats : "", render_s, ms);
  fflush(stdout);
}

int rf_out_results(const rf_render_opts *o, const rf_image *img, const rf_run_info *run,
                   const rf_worker_stats *per_worker, int workers, double t0, int frames_written) {
  char e[1024];
  int written = 0;
  /* A failure keeps the frames already complete: they replaced nothing but
   * their own earlier versions, and removing them would delete those too. */
  if (o->output && !frames_written && write_frames(o, img, &written) != 0) return 1;
  if (o->stats) {
    rf_run_info r = *run;
    r.wall_s = rf_out_now() - t0;
    if (rf_stats_write_json(o->stats, &r, per_worker, workers, e, sizeof e) != RF_OK)
      return rf_out_fail("--stats: %s", e);
  }
  if (!o->quiet) summary(o, per_worker, workers);
  return 0;
}
