/* Shadowed images under MPI, as floats: rf_mpi_render with a directional
 * light and shadows, under mpirun with P ranks, gathers on rank 0 the very
 * float image of the shm provider with P workers and of the unbricked
 * reference, at edge views (cameras and lights along the axes, straight up
 * and down, steep), odd image sizes, caches of 1 and 3 cells, light grid
 * spacings 1 to 4, shaded, unshaded and perspective. Every rank's eye and
 * light counts equal the shm worker's, both sweeps never refetch, the light
 * sweep loads no cell it does not sample, and MPI carries one request and
 * one reply per load of either sweep, the light from a coarser level
 * (levels 1 to 3, made by each rank from its own cells and shared) giving
 * the same bits with its cells copied locally, without a message. Each
 * case is checked to be shadowed (it differs from the same render without
 * shadows). On a difference rank 0 prints the case, the frame and the
 * first differing pixels. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "mpi/rf_mpi.h"
#include "rf_test_util.h"

#define NX 33
#define NY 29
#define NZ 27
#define CELL 8

typedef struct scase {
  const char *name;
  rf_projection proj;
  int width, height, frames, cache, shading, res, level;
  double az, el, rotate, light_az, light_el;
} scase;

static const scase cases[] = {
    {"axis cameras, light -y", RF_PROJECTION_PARALLEL, 97, 61, 4, 1, 1, 4, 0, 0, 0, 90, 0, 0},
    {"axis cameras, light +x, unshaded", RF_PROJECTION_PARALLEL, 61, 97, 4, 3, 0, 3, 0, 90, 0,
     90, 90, 0},
    {"camera el 89, light straight down", RF_PROJECTION_PARALLEL, 97, 61, 2, 1, 1, 2, 0, 180, 89,
     90, 0, 90},
    {"camera el -89, light straight up", RF_PROJECTION_PARALLEL, 61, 97, 2, 3, 1, 1, 0, 270, -89,
     90, 180, -90},
    {"perspective, light el 89", RF_PROJECTION_PERSPECTIVE, 97, 61, 3, 3, 1, 3, 0, 0, 0, 90, 270,
     89},
    {"light el -89, across octants", RF_PROJECTION_PARALLEL, 97, 61, 3, 1, 0, 4, 0, 45, -30, 135,
     270, -89},
    /* the light from a coarser level, each rank making its cells' part */
    {"light from level 1", RF_PROJECTION_PARALLEL, 61, 47, 2, 1, 1, 2, 1, 30, 20, 90, -60, 45},
    {"light from level 2 along +x, unshaded", RF_PROJECTION_PARALLEL, 47, 61, 2, 3, 0, 4, 2, 90,
     0, 90, 90, 0},
    {"light from level 3, perspective, el 89", RF_PROJECTION_PERSPECTIVE, 61, 47, 2, 1, 1, 8, 3,
     0, 0, 90, 270, 89},
};

static void settings_for(const scase *c, const rf_tf *tf, rf_render_settings *s) {
  rf_render_settings_default(s);
  s->width = c->width;
  s->height = c->height;
  s->frames = c->frames;
  s->camera.projection = c->proj;
  s->camera.azimuth = c->az;
  s->camera.elevation = c->el;
  s->camera.fov = 40;
  s->rotate = c->rotate;
  s->step = 0.6;
  s->tf = tf;
  s->cache_cells = c->cache;
  s->stripe = 3;
  s->workers = g_size;
  s->seed = 5;
  s->shading = c->shading;
  s->light = 1;
  s->shadows = 1;
  s->light_azimuth = c->light_az;
  s->light_elevation = c->light_el;
  s->shadow_res = c->res;
  s->shadow_level = c->level;
}

/* The first differing pixels of frame f, printed on rank 0. */
static void report(const scase *c, const char *what, const rf_image *want, const rf_image *got) {
  size_t n = (size_t)rf_image_width(want) * (size_t)rf_image_height(want);
  for (int f = 0; f < rf_image_frames(want); f++) {
    const float *a = rf_image_cframe(want, f), *b = rf_image_cframe(got, f);
    size_t bad = 0;
    for (size_t i = 0; i < n; i++)
      if (memcmp(a + 4 * i, b + 4 * i, 4 * sizeof(float)) != 0) {
        if (bad < 4)
          fprintf(stderr, "%s: %s frame %d pixel (%zu,%zu): want %.9g %.9g %.9g %.9g got "
                  "%.9g %.9g %.9g %.9g\n", c->name, what, f, i % (size_t)rf_image_width(want),
                  i / (size_t)rf_image_width(want), a[4 * i], a[4 * i + 1], a[4 * i + 2],
                  a[4 * i + 3], b[4 * i], b[4 * i + 1], b[4 * i + 2], b[4 * i + 3]);
        bad++;
      }
    if (bad) fprintf(stderr, "%s: %s frame %d: %zu of %zu pixels differ\n", c->name, what, f,
                     bad, n);
  }
}

/* Light-grid nodes: level L's dims, R / 2^L of its voxels apart. */
static int64_t nodes(int res, int level) {
  const int d[3] = {NX, NY, NZ};
  int64_t n = 1;
  for (int a = 0; a < 3; a++) {
    int64_t k = d[a];
    for (int l = 0; l < level; l++) k = (k + 1) / 2;
    n *= (k - 1 + (res >> level) - 1) / (res >> level) + 1;
  }
  return n;
}

static void compare(const scase *c, const rf_image *got, const rf_worker_stats *pw,
                    const rf_volume *vol, const rf_render_settings *s) {
  rf_image *shm = NULL, *ref = NULL, *lit = NULL;
  rf_worker_stats *rw = calloc((size_t)g_size, sizeof *rw);
  rf_render_settings rs = *s; /* mpi fetches ahead (not immediate); shm does so when told */
  rs.fetch_ahead = RF_FETCH_AHEAD_ALWAYS;
  CHECK(rft_render_shm(vol, &rs, CELL, &shm, rw, NULL) == RF_OK);
  CHECK(rf_image_create(&ref, s->width, s->height, s->frames) == RF_OK);
  CHECK(rf_render_reference(s, vol, ref) == RF_OK);
  if (shm && !rft_same_image(shm, got)) {
    CHECK(!"mpi image equals shm's");
    report(c, "mpi against shm", shm, got);
  }
  if (ref && !rft_same_image(ref, got)) {
    CHECK(!"mpi image equals the reference");
    report(c, "mpi against the reference", ref, got);
  }
  CHECK(rft_coverage(got) > 0.02 * s->width * s->height * s->frames);
  rf_render_settings unshadowed = *s;
  unshadowed.shadows = 0;
  CHECK(rft_render_shm(vol, &unshadowed, CELL, &lit, NULL, NULL) == RF_OK);
  CHECK(lit && !rft_same_image(lit, got)); /* the case is shadowed */
  uint64_t msgs = 0, loads = 0, light_loads = 0, rays = 0;
  for (int w = 0; w < g_size; w++) {
    const rf_worker_stats *p = &pw[w], *r = &rw[w];
    CHECK(p->rays == r->rays && p->samples == r->samples && p->phases == r->phases);
    CHECK(p->cells_needed == r->cells_needed && p->fetches == r->fetches);
    CHECK(p->wasted_fetches == r->wasted_fetches && p->refetches == r->refetches);
    CHECK(p->light_rays == r->light_rays && p->light_samples == r->light_samples);
    CHECK(p->light_cells_needed == r->light_cells_needed);
    CHECK(p->light_fetches == r->light_fetches && p->light_refetches == r->light_refetches);
    CHECK(p->refetches == 0 && p->light_refetches == 0);
    CHECK(p->light_fetches <= p->light_cells_needed);
    rays += p->light_rays;
    CHECK(p->fetches == p->cells_needed + p->wasted_fetches + p->refetches);
    msgs += p->messages;
    /* a coarser level's cells are local copies: no message */
    loads += p->fetches + (c->level ? 0 : p->light_fetches);
    light_loads += p->light_fetches;
  }
  CHECK(msgs == 2 * loads);
  CHECK(rays == (uint64_t)nodes(c->res, c->level)); /* the ranks split the nodes, one ray each */
  if (g_size > 1) CHECK(light_loads > 0);
  rf_image_close(&shm);
  rf_image_close(&ref);
  rf_image_close(&lit);
  free(rw);
}

static void run_case(const scase *c, const char *path, const rf_volume *vol, const rf_tf *tf) {
  rf_mpi_settings ms;
  rf_mpi *m = NULL;
  char err[256] = "";
  rft_mpi_raw_settings(&ms, path, vol, CELL);
  ms.seed = 5;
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
  int before = g_fail;
  rf_status st = rf_mpi_render(m, &s, img, pw, err, sizeof err);
  CHECK(st == RF_OK);
  if (st != RF_OK) fprintf(stderr, "rank %d: %s: %s\n", g_rank, c->name, err);
  rf_mpi_close(&m);
  if (g_rank == 0 && st == RF_OK) compare(c, img, pw, vol, &s);
  if (g_rank == 0) printf("%s: %s\n", c->name, g_fail > before ? "FAIL" : "ok");
  rf_image_close(&img);
  free(pw);
}

/* The ranks split the light sweep by worker count: settings that name
 * another count than the ranks would leave a share of the segments to no
 * rank, so every rank refuses (RF_EINVAL) before it loads anything, and
 * nobody waits for a peer that has left. */
static void workers_must_be_the_ranks(const char *path, const rf_volume *vol, const rf_tf *tf) {
  rf_mpi_settings ms;
  rf_mpi *m = NULL;
  char err[256] = "";
  rft_mpi_raw_settings(&ms, path, vol, CELL);
  CHECK(rf_mpi_create(&m, &ms, err, sizeof err) == RF_OK);
  if (!m) return;
  rf_render_settings s;
  settings_for(&cases[0], tf, &s);
  s.workers = g_size + 1;
  rf_mpi_config cfg = {.mpi = m};
  rf_provider *p = NULL;
  rf_image *img = NULL;
  rf_worker_stats ws;
  CHECK(rf_provider_open(&p, &rf_mpi_methods, &cfg) == RF_OK);
  CHECK(rf_image_create(&img, s.width, s.height, s.frames) == RF_OK);
  CHECK(rf_worker_render(&s, p, g_rank, img, &ws) == RF_EINVAL);
  CHECK(ws.light_fetches == 0 && ws.fetches == 0);
  rf_provider_close(&p);
  rf_image_close(&img);
  rf_mpi_close(&m);
  if (g_rank == 0) printf("workers other than the ranks: refused at every rank\n");
}

int main(int argc, char **argv) {
  rft_mpi_init(&argc, &argv);
  char path[256] = "";
  rf_volume *vol = rft_volume(NX, NY, NZ, RF_DTYPE_UINT8, 1.0);
  rf_tf *tf = NULL;
  double lo, hi;
  CHECK(vol && rf_tf_parse("ramp:0.15,0.85,0.7", &tf, NULL, 0) == RF_OK);
  rf_volume_minmax(vol, &lo, &hi);
  CHECK(rf_tf_set_range(tf, lo, hi) == RF_OK && rf_tf_prepare(tf, 0.6) == RF_OK);
  if (g_rank == 0) {
    snprintf(path, sizeof path, "/tmp/rf-mpi-shadows-%d.raw", (int)getpid());
    const rf_volume_info *vi = rf_volume_get_info(vol);
    size_t n = (size_t)vi->dims[0] * (size_t)vi->dims[1] * (size_t)vi->dims[2];
    FILE *f = fopen(path, "wb");
    CHECK(f && fwrite(rf_volume_cdata(vol), 1, n, f) == n);
    CHECK(f && fclose(f) == 0);
  }
  MPI_Bcast(path, sizeof path, MPI_CHAR, 0, MPI_COMM_WORLD);
  for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) run_case(&cases[i], path, vol, tf);
  workers_must_be_the_ranks(path, vol, tf);
  rf_tf_close(&tf);
  rf_volume_close(&vol);
  const char *files[] = {path};
  return rft_mpi_end(files, 1);
}
