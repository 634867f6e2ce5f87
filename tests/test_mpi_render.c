/* rf_mpi_render against the shm provider, under mpirun with P ranks: for
 * parallel and perspective views, one and several frames per phase, phases
 * across octants, caches of 1 and 4 cells, a baseline traversal and added
 * latency, the image gathered on rank 0 is bit-identical to shm's with P
 * workers, and every rank's counts (rays, samples, cells_needed, fetches,
 * wasted, refetches) equal the shm worker's; the ray-front never refetches.
 * mpi's fetches are not immediate, so by default it fetches ahead, as shm
 * does when told to (RF_FETCH_AHEAD_ALWAYS); told never, mpi fetches on
 * activation (each fetch waited for while serving the peers), as shm does by
 * default, and wastes no fetch. Rank 0 renders the shm reference
 * in-process. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "mpi/rf_mpi.h"
#include "rf_test_util.h"

#define NX 40
#define NY 36
#define NZ 30
#define CELL 8

typedef struct tcase {
  const char *name;
  rf_projection proj;
  rf_traversal trav;
  int cache, frames, fpp, stripe;
  double az, el, rotate, latency_ms;
  rf_fetch_ahead fetch; /* mpi's; the shm reference's is what mpi's resolves to */
} tcase;

static const tcase cases[] = {
    {"parallel C=4 3 frames/phase", RF_PROJECTION_PARALLEL, RF_TRAVERSAL_RAYFRONT, 4, 3, 0, 4,
     30, 20, 2, 0, RF_FETCH_AHEAD_AUTO},
    {"parallel C=1 across octants", RF_PROJECTION_PARALLEL, RF_TRAVERSAL_RAYFRONT, 1, 4, 0, 3,
     80, -25, 35, 0, RF_FETCH_AHEAD_AUTO},
    {"perspective C=1 2 frames", RF_PROJECTION_PERSPECTIVE, RF_TRAVERSAL_RAYFRONT, 1, 2, 0, 5,
     200, 35, 1, 0, RF_FETCH_AHEAD_AUTO},
    {"perspective C=4 1 frame/phase", RF_PROJECTION_PERSPECTIVE, RF_TRAVERSAL_RAYFRONT, 4, 2, 1,
     2, 10, 5, 3, 0, RF_FETCH_AHEAD_AUTO},
    {"scanline C=3", RF_PROJECTION_PARALLEL, RF_TRAVERSAL_SCANLINE, 3, 2, 0, 4, 120, 10, 4, 0,
     RF_FETCH_AHEAD_AUTO},
    {"parallel C=4 latency 2 ms", RF_PROJECTION_PARALLEL, RF_TRAVERSAL_RAYFRONT, 4, 1, 0, 4, 300,
     40, 0, 2.0, RF_FETCH_AHEAD_AUTO},
    {"parallel C=4 3 frames/phase on activation", RF_PROJECTION_PARALLEL, RF_TRAVERSAL_RAYFRONT, 4,
     3, 0, 4, 30, 20, 2, 0, RF_FETCH_AHEAD_NEVER},
    {"perspective C=1 on activation, latency 1 ms", RF_PROJECTION_PERSPECTIVE,
     RF_TRAVERSAL_RAYFRONT, 1, 2, 1, 2, 10, 5, 3, 1.0, RF_FETCH_AHEAD_NEVER},
};

static void settings_for(const tcase *c, const rf_tf *tf, rf_render_settings *s) {
  rf_render_settings_default(s);
  s->width = 48;
  s->height = 40;
  s->frames = c->frames;
  s->frames_per_phase = c->fpp;
  s->camera.projection = c->proj;
  s->camera.azimuth = c->az;
  s->camera.elevation = c->el;
  s->camera.fov = 40;
  s->rotate = c->rotate;
  s->step = 0.7;
  s->tf = tf;
  s->traversal = c->trav;
  s->cache_cells = c->cache;
  s->stripe = c->stripe;
  s->workers = g_size;
  s->seed = 11;
  s->fetch_ahead = c->fetch;
}

static void compare(const tcase *c, const rf_image *got, const rf_worker_stats *pw,
                    const rf_volume *vol, const rf_render_settings *s) {
  rf_image *ref = NULL;
  rf_worker_stats *rw = calloc((size_t)g_size, sizeof *rw);
  rf_render_settings rs = *s;
  if (rs.fetch_ahead == RF_FETCH_AHEAD_AUTO) rs.fetch_ahead = RF_FETCH_AHEAD_ALWAYS;
  else if (rs.fetch_ahead == RF_FETCH_AHEAD_NEVER) rs.fetch_ahead = RF_FETCH_AHEAD_AUTO;
  CHECK(rft_render_shm(vol, &rs, CELL, &ref, rw, NULL) == RF_OK);
  CHECK(ref && rft_same_image(ref, got));
  CHECK(ref && rft_coverage(ref) > 1.0);
  uint64_t msgs = 0, fetches = 0;
  for (int w = 0; w < g_size; w++) {
    CHECK(pw[w].rays == rw[w].rays && pw[w].samples == rw[w].samples);
    CHECK(pw[w].cells_needed == rw[w].cells_needed && pw[w].fetches == rw[w].fetches);
    CHECK(pw[w].wasted_fetches == rw[w].wasted_fetches);
    CHECK(pw[w].refetches == rw[w].refetches && pw[w].phases == rw[w].phases);
    if (c->trav == RF_TRAVERSAL_RAYFRONT) CHECK(pw[w].refetches == 0);
    if (c->fetch == RF_FETCH_AHEAD_NEVER)
      CHECK(pw[w].wasted_fetches == 0 && pw[w].fetches == pw[w].cells_needed);
    msgs += pw[w].messages;
    fetches += pw[w].fetches;
  }
  CHECK(msgs == 2 * fetches);
  if (g_size > 1) CHECK(fetches > 0);
  rf_image_close(&ref);
  free(rw);
}

static void run_case(const tcase *c, const char *path, const rf_volume *vol, const rf_tf *tf) {
  rf_mpi_settings ms;
  rf_mpi *m = NULL;
  char err[256] = "";
  rft_mpi_raw_settings(&ms, path, vol, CELL);
  ms.seed = 11;
  ms.latency_ms = c->latency_ms;
  CHECK(rf_mpi_create(&m, &ms, err, sizeof err) == RF_OK);
  if (!m) return;
  rf_render_settings s;
  settings_for(c, tf, &s);
  rf_image *img = NULL;
  rf_worker_stats *pw = NULL;
  if (g_rank == 0) {
    CHECK(rf_image_create(&img, s.width, s.height, s.frames) == RF_OK);
    pw = calloc((size_t)g_size, sizeof *pw);
  }
  rf_status st = rf_mpi_render(m, &s, img, pw, err, sizeof err);
  CHECK(st == RF_OK);
  if (st != RF_OK) fprintf(stderr, "rank %d: %s: %s\n", g_rank, c->name, err);
  if (c == &cases[0]) { /* the same rf_mpi renders again, to the same image */
    rf_image *again = NULL;
    rf_worker_stats *pw2 = g_rank == 0 ? calloc((size_t)g_size, sizeof *pw2) : NULL;
    if (g_rank == 0) CHECK(rf_image_create(&again, s.width, s.height, s.frames) == RF_OK);
    CHECK(rf_mpi_render(m, &s, again, pw2, err, sizeof err) == RF_OK);
    if (g_rank == 0) CHECK(again && rft_same_image(img, again) && pw2[0].fetches == pw[0].fetches &&
                            pw2[0].messages == pw[0].messages);
    rf_image_close(&again);
    free(pw2);
  }
  rf_mpi_close(&m);
  if (g_rank == 0 && st == RF_OK) compare(c, img, pw, vol, &s);
  if (g_rank == 0) printf("%s: %s\n", c->name, g_fail ? "FAIL" : "ok");
  rf_image_close(&img);
  free(pw);
}

/* rf_mpi on the raw file path and the settings of the first case; 0 if the
 * create failed (counted). */
static int open_first_case(const char *path, const rf_volume *vol, const rf_tf *tf, rf_mpi **m,
                           rf_render_settings *s, char *err, size_t errlen) {
  rf_mpi_settings ms;
  rft_mpi_raw_settings(&ms, path, vol, CELL);
  CHECK(rf_mpi_create(m, &ms, err, errlen) == RF_OK);
  if (!*m) return 0;
  settings_for(&cases[0], tf, s);
  return 1;
}

/* A render failing on one rank (bad settings there) fails all, naming it. */
static void run_failure(const char *path, const rf_volume *vol, const rf_tf *tf) {
  rf_mpi *m = NULL;
  char err[256] = "";
  rf_render_settings s;
  if (!open_first_case(path, vol, tf, &m, &s, err, sizeof err)) return;
  if (g_rank == g_size - 1) s.cache_cells = 0;
  rf_image *img = NULL;
  rf_worker_stats pw[8];
  if (g_rank == 0) CHECK(rf_image_create(&img, s.width, s.height, s.frames) == RF_OK);
  rf_status st = rf_mpi_render(m, &s, img, pw, err, sizeof err);
  CHECK(st == RF_ERANGE);
  CHECK(strstr(err, "cache") != NULL);
  rf_mpi_close(&m);
  rf_image_close(&img);
}

/* ---- a rank that fails on its own mid-sweep, with a synchronising hook ---- */

/* A provider over the MPI one whose request fails after fail_after calls. */
typedef struct flaky_config {
  rf_mpi *m;
  int fail_after; /* < 0: never */
} flaky_config;

typedef struct flaky {
  rf_provider *inner;
  int left;
} flaky;

#define INNER(st) rf_provider_get_methods(((flaky *)(st))->inner)
#define ISTATE(st) rf_provider_state(((flaky *)(st))->inner)

static rf_status fl_open(void *st, const void *config) {
  const flaky_config *c = config;
  rf_mpi_config mc = {c->m};
  ((flaky *)st)->left = c->fail_after;
  return rf_provider_open(&((flaky *)st)->inner, &rf_mpi_methods, &mc);
}
static void fl_close(void *st) { rf_provider_close(&((flaky *)st)->inner); }
static rf_status fl_describe(void *st, rf_grid *g) { return INNER(st)->describe(ISTATE(st), g); }
static rf_status fl_ranges(void *st, float *lo, float *hi) {
  return INNER(st)->cell_ranges(ISTATE(st), lo, hi);
}
static int fl_is_home(void *st, int64_t c) { return INNER(st)->is_home(ISTATE(st), c); }
static rf_status fl_home(void *st, int64_t c, int channel, rf_cell_ref *out) {
  return INNER(st)->home_ref(ISTATE(st), c, channel, out);
}
static rf_status fl_cell_type(void *st, rf_dtype *t) { return INNER(st)->cell_type(ISTATE(st), t); }
static rf_status fl_fetch(void *st, rf_cell_request *req) {
  flaky *f = st;
  if (f->left == 0) return RF_EIO;
  if (f->left > 0) f->left--;
  return INNER(st)->fetch(ISTATE(st), req);
}
static rf_status fl_poll(void *st, int *s, int max, int *n) {
  return INNER(st)->poll(ISTATE(st), s, max, n);
}
static rf_status fl_wait(void *st, int *s, int max, int *n) {
  return INNER(st)->wait(ISTATE(st), s, max, n);
}
static rf_status fl_finish(void *st) { return INNER(st)->finish(ISTATE(st)); }

static const rf_provider_methods flaky_methods = {
    .version = RF_PROVIDER_VERSION, .name = "flaky-mpi", .state_size = sizeof(flaky),
    .open = fl_open, .close = fl_close, .describe = fl_describe, .cell_ranges = fl_ranges,
    .is_home = fl_is_home, .poll = fl_poll, .wait = fl_wait, .finish = fl_finish,
    .cell_type = fl_cell_type, .home_ref = fl_home, .fetch = fl_fetch};

typedef struct sync_hook {
  rf_mpi *m;
  const rf_render_settings *s;
  rf_image *img;
  int calls, gathers;
} sync_hook;

/* What rf-render's --wave does: sync, then gather the partial frame. */
static int sync_layer(void *user, int worker, int phase, int f0, int layer, int layers) {
  sync_hook *h = user;
  int stop = 1;
  (void)worker, (void)phase, (void)layers;
  h->calls++;
  if (rf_mpi_layer_sync(h->m, layer, &stop) != RF_OK || stop) return 1;
  h->gathers++;
  return rf_mpi_gather_frames(h->m, h->s, h->img, f0, 1) != RF_OK;
}

static void run_one_fails(const char *path, const rf_volume *vol, const rf_tf *tf) {
  rf_mpi *m = NULL;
  char err[256] = "";
  rf_render_settings s;
  if (!open_first_case(path, vol, tf, &m, &s, err, sizeof err)) return;
  s.cache_cells = 2;
  rf_image *img = NULL;
  CHECK(rf_image_create(&img, s.width, s.height, s.frames) == RF_OK);
  sync_hook h = {m, &s, img, 0, 0};
  s.on_layer = sync_layer;
  s.user = &h;
  flaky_config fc = {m, g_rank == g_size - 1 ? 3 : -1};
  rf_provider *p = NULL;
  rf_worker_stats ws;
  CHECK(rf_provider_open(&p, &flaky_methods, &fc) == RF_OK);
  rf_status st = rf_worker_render(&s, p, g_rank, img, &ws);
  CHECK(st == (g_rank == g_size - 1 ? RF_EIO : RF_EABORT));
  CHECK(rf_mpi_finish(m) == RF_OK);
  snprintf(err, sizeof err, "rank %d failed", g_rank);
  st = rf_mpi_agree(MPI_COMM_WORLD, st, err, sizeof err);
  char want[64];
  snprintf(want, sizeof want, "rank %d failed", g_size - 1);
  CHECK(st == RF_EIO && strcmp(err, want) == 0); /* the cause, not an abort */
  CHECK(h.calls >= 1 && h.gathers == h.calls - 1);
  rf_provider_close(&p);
  rf_mpi_close(&m);
  rf_image_close(&img);
}

static int write_raw(const rf_volume *v, const char *path) {
  const rf_volume_info *vi = rf_volume_get_info(v);
  size_t n = (size_t)(vi->dims[0] * vi->dims[1] * vi->dims[2]);
  FILE *f = fopen(path, "wb");
  if (!f) return -1;
  size_t w = fwrite(rf_volume_cdata(v), rf_dtype_size(vi->dtype), n, f);
  return fclose(f) == 0 && w == n ? 0 : -1;
}

int main(int argc, char **argv) {
  rft_mpi_init(&argc, &argv);
  char path[256] = "";
  rf_volume *vol = rft_volume(NX, NY, NZ, RF_DTYPE_UINT16, 1.0);
  rf_tf *tf = NULL;
  double lo, hi;
  CHECK(vol && rf_tf_parse("ramp:0.2,0.8,0.6", &tf, NULL, 0) == RF_OK);
  rf_volume_minmax(vol, &lo, &hi);
  CHECK(rf_tf_set_range(tf, lo, hi) == RF_OK && rf_tf_prepare(tf, 0.7) == RF_OK);
  if (g_rank == 0) {
    snprintf(path, sizeof path, "/tmp/rf-mpi-render-%d.raw", (int)getpid());
    CHECK(write_raw(vol, path) == 0);
  }
  MPI_Bcast(path, sizeof path, MPI_CHAR, 0, MPI_COMM_WORLD);
  for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) run_case(&cases[i], path, vol, tf);
  if (g_size <= 8) run_failure(path, vol, tf);
  if (g_size > 1) run_one_fails(path, vol, tf);
  if (g_rank == 0 && g_size > 1) printf("one rank fails mid-sweep: %s\n", g_fail ? "FAIL" : "ok");
  rf_tf_close(&tf);
  rf_volume_close(&vol);
  const char *files[] = {path};
  return rft_mpi_end(files, 1);
}
