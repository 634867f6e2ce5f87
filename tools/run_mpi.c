/* rf-render --provider=mpi, one process per rank under mpirun: every rank
 * loads only its home cells (rf_mpi_create), renders its own stripes with
 * remote fetches from the other ranks, and rank 0 gathers the image and every
 * rank's counters and writes the frames, the stats and the summary.
 *
 * Every failure is agreed on by all ranks before any goes on, and only rank 0
 * prints, so a bad input ends every rank with one line and exit code 1, not a
 * hang. MPI_Abort is the last resort, for a failure MPI itself reports.
 */
#include <fcntl.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "mpi/rf_mpi.h"
#include "levels.h"
#include "output.h"

#define RF_TOOL_PEER_TIMEOUT_S 600.0

typedef struct mpi_run {
  rf_mpi *m;
  rf_tf *tf;
  rf_image *img;           /* every rank's own; rank 0's receives the gather */
  rf_worker_stats *stats;  /* rank 0 */
  int rank, size;
} mpi_run;

/* --wave under MPI: after every layer every rank sends its rows of the
 * phase's first frame to rank 0, which writes the partial image; progress
 * (rank 0) is passed on to output.c's bar. */
typedef struct wave_hook {
  mpi_run *r;
  const rf_render_opts *o;
  const rf_render_settings *s;
  rf_progress_hook progress;
  void *progress_user;
  int serial;
  int failed;
} wave_hook;

/* The status every rank agrees on; rank 0 prints the agreed message. */
static int agreed_fail(const mpi_run *r, rf_status st, const char *msg) {
  if (st == RF_EPEER) {
    if (msg && msg[0]) /* a silent peer: the line names it (rf_mpi_settings.peer_timeout_s) */
      fprintf(stderr, "rf-render: %s; aborting\n", msg);
    else
      fprintf(stderr, "rf-render: rank %d: MPI failed; aborting\n", r->rank);
    MPI_Abort(MPI_COMM_WORLD, 1);
  }
  if (r->rank == 0) rf_out_fail("%s", msg);
  return 1;
}

/* Build the transfer function exactly as the other runners do. Only rank 0
 * may print; a rank that fails alone is named by rank 0. */
static int build_tf(mpi_run *r, const rf_render_opts *o) {
  double lo, hi;
  int rc, saved = -1;
  rf_mpi_value_range(r->m, &lo, &hi);
  if (r->rank != 0) {
    fflush(stderr);
    saved = dup(2);
    int null = open("/dev/null", O_WRONLY);
    if (null >= 0) dup2(null, 2), close(null);
  }
  rc = rf_out_tf(o, rf_mpi_grid(r->m), lo, hi, &r->tf);
  if (saved >= 0) dup2(saved, 2), close(saved);
  int mine = rc ? r->rank : r->size, first = r->size;
  if (MPI_Allreduce(&mine, &first, 1, MPI_INT, MPI_MIN, MPI_COMM_WORLD) != MPI_SUCCESS)
    return agreed_fail(r, RF_EPEER, "");
  if (first != 0 && first < r->size && r->rank == 0)
    rf_out_fail("rank %d: cannot build the transfer function %s", first, o->tf_spec);
  return first < r->size;
}

static void wave_progress(void *user, int worker, uint64_t done, uint64_t total) {
  wave_hook *h = user;
  if (h->progress) h->progress(h->progress_user, worker, done, total);
}

/* One call per layer on every rank, each call the same collectives, so the
 * counts always match. First all ranks learn whether one of them failed on
 * its own (it calls once more with layer -1): then all abort together. Else
 * rank 0 gathers the frame and writes it, and tells everyone how that went. */
static int wave_layer(void *user, int worker, int phase, int first_frame, int layer,
                      int layers) {
  wave_hook *h = user;
  rf_mpi *m = h->r->m;
  char path[4096];
  MPI_Request req;
  int stop = 1, bad = 1;
  (void)worker, (void)phase, (void)layers;
  if (rf_mpi_layer_sync(m, layer, &stop) != RF_OK || stop) return 1;
  rf_status st = rf_mpi_gather_frames(m, h->s, h->r->img, first_frame, 1);
  if (h->r->rank == 0) {
    snprintf(path, sizeof path, h->o->wave, h->serial);
    if (st != RF_OK)
      rf_out_fail("--wave: cannot gather the partial image: %s", rf_strerror(st));
    else if (rf_out_wave_write(h->r->img, first_frame, path) == 0)
      bad = 0;
  }
  h->serial++;
  if (MPI_Ibcast(&bad, 1, MPI_INT, 0, rf_mpi_comm(m), &req) != MPI_SUCCESS ||
      rf_mpi_wait_serving(m, &req) != RF_OK)
    bad = 1;
  h->failed |= bad;
  return bad;
}

static void wave_init(wave_hook *h, mpi_run *r, const rf_render_opts *o,
                      rf_render_settings *s) {
  *h = (wave_hook){r, o, s, s->on_progress, s->user, 0, 0};
  s->on_layer = wave_layer;
  s->on_progress = h->progress ? wave_progress : NULL;
  s->user = h;
}

/* ---- the settings every rank must share ---------------------------------- */

/* One setting as text: what is compared between ranks, and what the line
 * shows when they differ. */
typedef struct setting {
  char name[24];
  char value[232];
} setting;

enum { N_SETTINGS = 32 };

static void put(setting *s, int *n, const char *name, const char *fmt, ...)
    __attribute__((format(printf, 4, 5)));
static void put(setting *s, int *n, const char *name, const char *fmt, ...) {
  va_list ap;
  setting *t = &s[(*n)++];
  memset(t, 0, sizeof *t);
  snprintf(t->name, sizeof t->name, "%s", name);
  va_start(ap, fmt);
  vsnprintf(t->value, sizeof t->value, fmt, ap);
  va_end(ap);
}

/* Everything that decides the image, the phases or the collectives: a rank
 * that differs would render a different image into the gather or wait in a
 * collective its peers never enter. */
static int collect_settings(const rf_render_opts *o, setting *s) {
  const rf_render_settings *e = &o->settings;
  int n = 0;
  put(s, &n, "--provider", "%s", o->provider);
  put(s, &n, "--size", "%dx%d", e->width, e->height);
  put(s, &n, "--frames", "%d", e->frames);
  put(s, &n, "--rotate", "%.17g", e->rotate);
  put(s, &n, "--projection", "%s", e->camera.projection == RF_PROJECTION_PERSPECTIVE
                                       ? "perspective" : "parallel");
  put(s, &n, "--azimuth", "%.17g", e->camera.azimuth);
  put(s, &n, "--elevation", "%.17g", e->camera.elevation);
  put(s, &n, "--zoom", "%.17g", e->camera.zoom);
  put(s, &n, "--fov", "%.17g", e->camera.fov);
  put(s, &n, "--step", "%.17g", e->step);
  put(s, &n, "--tf", "%s", o->tf_spec ? o->tf_spec : "");
  if (o->have_range) put(s, &n, "--range", "%.17g,%.17g", o->range[0], o->range[1]);
  else put(s, &n, "--range", "(the data's)");
  put(s, &n, "--shading", "%s", e->shading ? "on" : "off");
  put(s, &n, "--no-skip", "%s", e->skip_empty ? "off" : "on");
  put(s, &n, "--opacity-threshold", "%.9g", (double)e->opacity_threshold);
  put(s, &n, "--traversal", "%s", rf_traversal_name(e->traversal));
  put(s, &n, "--cache", "%d", e->cache_cells);
  put(s, &n, "--cell", "%d%s", o->cell, o->cell_given ? "" : " (default)");
  put(s, &n, "--stripe", "%d", e->stripe);
  put(s, &n, "--seed", "%llu", (unsigned long long)e->seed);
  if (o->frames_per_phase_auto) put(s, &n, "--frames-per-phase", "auto");
  else put(s, &n, "--frames-per-phase", "%d", e->frames_per_phase);
  put(s, &n, "--wave", "%s", o->wave ? "on" : "off");
  put(s, &n, "raw input (--dims, --dtype, --spacing)", "%s%lld,%lld,%lld %s%d %s%.17g,%.17g,%.17g",
      o->hints.have_dims ? "" : "no dims ", (long long)o->hints.dims[0],
      (long long)o->hints.dims[1], (long long)o->hints.dims[2],
      o->hints.have_dtype ? "" : "no dtype ", (int)o->hints.dtype,
      o->hints.have_spacing ? "" : "no spacing ", o->hints.spacing[0], o->hints.spacing[1],
      o->hints.spacing[2]);
  /* Not the --volume path: copies may sit at different paths; the contents
   * are compared by rf_mpi_create (rf_volume_identity). */
  return n;
}

int rf_tool_ranks_agree(const rf_render_opts *o, int rank, int size) {
  setting mine[N_SETTINGS + 2], ref[N_SETTINGS + 2];
  char e[1024] = "";
  memset(mine, 0, sizeof mine);
  int n = collect_settings(o, mine);
  memcpy(ref, mine, sizeof ref);
  if (MPI_Bcast(ref, (int)sizeof ref, MPI_BYTE, 0, MPI_COMM_WORLD) != MPI_SUCCESS) {
    fprintf(stderr, "rf-render: rank %d: MPI failed; aborting\n", rank);
    MPI_Abort(MPI_COMM_WORLD, 1);
  }
  rf_status st = RF_OK;
  for (int i = 0; i < n && st == RF_OK; i++)
    if (strcmp(mine[i].name, ref[i].name) != 0 || strcmp(mine[i].value, ref[i].value) != 0) {
      snprintf(e, sizeof e,
               "rank %d: %.40s is %.240s here but %.240s on rank 0: every rank must run the "
               "same rf-render command", rank, mine[i].name, mine[i].value, ref[i].value);
      st = RF_EINVAL;
    }
  st = rf_mpi_agree(MPI_COMM_WORLD, st, e, sizeof e);
  if (st == RF_EPEER) {
    fprintf(stderr, "rf-render: rank %d: MPI failed; aborting\n", rank);
    MPI_Abort(MPI_COMM_WORLD, 1);
  }
  if (st != RF_OK && rank == 0) rf_out_fail("%s", e);
  (void)size;
  return st == RF_OK ? 0 : 1;
}

int rf_tool_ranks_check(const rf_render_opts *o) {
  int inited = 0, rank = 0, size = 1;
  MPI_Initialized(&inited);
  if (!inited && MPI_Init(NULL, NULL) != MPI_SUCCESS) return rf_out_fail("MPI_Init failed");
  MPI_Comm_rank(MPI_COMM_WORLD, &rank);
  MPI_Comm_size(MPI_COMM_WORLD, &size);
  int rc = size > 1 ? rf_tool_ranks_agree(o, rank, size) : 0;
  MPI_Finalize();
  return rc;
}

static int load(mpi_run *r, rf_render_opts *o) {
  char e[1024];
  rf_mpi_settings ms;
  rf_mpi_settings_default(&ms);
  ms.volume = o->volume;
  ms.hints = o->hints;
  ms.cell = o->cell;
  ms.cell_must_match = o->cell_given; /* as --provider=disk: an explicit --cell must fit */
  ms.seed = o->settings.seed;
  ms.latency_ms = o->latency_ms;
  ms.bandwidth_mbs = o->bandwidth_mbs;
  /* A stopped or hung rank would leave every other one waiting forever (mpirun
   * only notices ranks that exit). The engine serves its peers after every
   * ray step, so ten minutes without an answer is not a busy peer. */
  ms.peer_timeout_s = RF_TOOL_PEER_TIMEOUT_S;
  rf_status st = rf_mpi_create(&r->m, &ms, e, sizeof e);
  if (st != RF_OK) return agreed_fail(r, st, e);
  rf_tool_default_step(o, rf_mpi_grid(r->m)); /* the step follows the level loaded */
  rf_tool_shadow_levels(o, rf_mpi_grid(r->m)); /* the light's level: size and cell edge */
  return build_tf(r, o);
}

/* --memory under MPI: every rank holds its slots, its rays and every frame
 * (rank 0 gathers them). The ranks take the smallest limit among them, so
 * they all plan the same phases; the plan is then the same everywhere and
 * only rank 0 reports. */
static int plan_memory(mpi_run *r, const rf_render_opts *o, rf_render_settings *s) {
  unsigned long long mine = o->memory ? o->memory : rf_out_default_memory(), lim = mine;
  int saved = -1;
  if (MPI_Allreduce(&mine, &lim, 1, MPI_UNSIGNED_LONG_LONG, MPI_MIN, MPI_COMM_WORLD) !=
      MPI_SUCCESS)
    return agreed_fail(r, RF_EPEER, "");
  s->workers = r->size;
  if (r->rank != 0) {
    fflush(stderr);
    saved = dup(2);
    int null = open("/dev/null", O_WRONLY);
    if (null >= 0) dup2(null, 2), close(null);
  }
  int rc = rf_out_plan_memory(o, s, rf_mpi_grid(r->m), 1, 0, (uint64_t)lim);
  if (saved >= 0) dup2(saved, 2), close(saved);
  return rc;
}

static int render(mpi_run *r, const rf_render_opts *o, rf_render_settings *s) {
  char e[1024];
  rf_out_hooks hooks = {0};
  wave_hook wave;
  s->tf = r->tf;
  s->workers = r->size;
  rf_status st = rf_image_create(&r->img, s->width, s->height, s->frames);
  if (st == RF_OK && r->rank == 0) {
    r->stats = calloc((size_t)r->size, sizeof *r->stats);
    if (!r->stats) st = RF_ENOMEM;
    if (st == RF_OK && o->progress && rf_out_hooks_init(&hooks, o, s, r->img, 1, -1) != 0)
      st = RF_ENOMEM;
  }
  if (o->wave) wave_init(&wave, r, o, s);
  snprintf(e, sizeof e, "image %dx%d x %d frames: %s", s->width, s->height, s->frames,
           rf_strerror(st));
  st = rf_mpi_agree(MPI_COMM_WORLD, st, e, sizeof e);
  if (st == RF_OK) st = rf_mpi_render(r->m, s, r->img, r->stats, e, sizeof e);
  rf_out_hooks_finish(&hooks);
  if (st != RF_OK && o->wave && wave.failed) return 1; /* rank 0 said why */
  return st == RF_OK ? 0 : agreed_fail(r, st, e);
}

/* Rank 0 writes; everyone learns how that went and exits with it. */
static int results(mpi_run *r, const rf_render_opts *o, double t0) {
  int rc = 0;
  if (r->rank == 0) {
    rf_run_info run;
    rf_out_run_info(&run, o, rf_mpi_grid(r->m));
    run.workers = r->size;
    rc = rf_out_results(o, r->img, &run, r->stats, r->size, t0, 0);
  }
  if (MPI_Bcast(&rc, 1, MPI_INT, 0, MPI_COMM_WORLD) != MPI_SUCCESS)
    return agreed_fail(r, RF_EPEER, "");
  return rc;
}

int rf_tool_run_ranks(const rf_render_opts *o, const rf_provider_entry *e) {
  double t0 = rf_out_now();
  int inited = 0;
  mpi_run r = {0};
  (void)e; /* the one ranks back-end: rf_mpi_methods, inside rf_mpi_render */
  MPI_Initialized(&inited);
  if (!inited && MPI_Init(NULL, NULL) != MPI_SUCCESS) return rf_out_fail("MPI_Init failed");
  MPI_Comm_rank(MPI_COMM_WORLD, &r.rank);
  MPI_Comm_size(MPI_COMM_WORLD, &r.size);
  rf_render_opts opts = *o;
  rf_render_settings s = o->settings;
  int rc = r.size > 1 ? rf_tool_ranks_agree(o, r.rank, r.size) : 0;
  if (rc == 0) {
    /* Rank 0 writes the outputs: it checks them, and everyone learns. */
    rc = r.rank == 0 ? rf_out_check_outputs(o) : 0;
    if (MPI_Bcast(&rc, 1, MPI_INT, 0, MPI_COMM_WORLD) != MPI_SUCCESS) rc = 1;
  }
  if (rc != 0) {
    MPI_Finalize();
    return rc;
  }
  rc = load(&r, &opts);
  o = &opts;
  s.step = opts.settings.step; /* what load chose for the grid loaded */
  s.shadow_res = opts.settings.shadow_res;
  s.shadow_level = opts.settings.shadow_level;
  if (rc == 0) rc = plan_memory(&r, o, &s);
  if (rc == 0) rc = render(&r, o, &s);
  if (rc == 0) rc = results(&r, o, t0);
  rf_mpi_close(&r.m);
  rf_tf_close(&r.tf);
  rf_image_close(&r.img);
  free(r.stats);
  MPI_Finalize();
  return rc;
}
