/* One provider conformance suite, the same cases against every back-end: shm,
 * disk (a store written from the volume into a scratch directory) and the
 * fake provider in the unit build; mpi in the MPI build (RFT_CONFORMANCE_MPI,
 * under mpirun, one provider per rank). Cases: describe gives the grid
 * rf_grid_init gives for the volume and cell; every cell, through home_cell
 * or request + poll / wait, is bit-identical to rf_cell_extract of the
 * volume, and through home_ref or fetch (the typed methods, where the table
 * has them) to rf_cell_extract_native, in the volume's own type, with exact
 * counters; misuse gets each back-end's documented
 * status; wait with nothing in flight is RF_EPROVIDER, an unknown control op
 * RF_ENOTSUP and last_error is empty; and renders of edge views (azimuth 0,
 * 90, 180, 270, elevation +-89, odd image sizes, perspective) are
 * bit-identical to rf_render_reference (and so to each other). */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#ifdef RFT_CONFORMANCE_MPI
#include "mpi/rf_mpi.h"
#include "rf_test_util.h"
#else
#include <cmocka.h>
#define RFT_TAG "conformance"
#include "disk/rf_disk.h"
#include "rf_test_util.h"
#include "fake_provider.h"

/* A failed check ends the case (CMocka); the MPI build counts it instead. */
#define CHECK(cond) assert_true(cond)
#endif

#define WORKERS 2 /* provider instances of the threaded back-ends */
#define NX 29
#define NY 23
#define NZ 19
#define CELL 8
#define MAXW 4
#define CTL_UNKNOWN 0x7fff

typedef enum kind { SHM, DISK, FAKE, MPI } kind;

/* What a back-end documents where they differ. */
typedef struct expect {
  rf_status bad_cell;   /* request of cell -1 or cells_total */
  rf_status null_dst;   /* request into a NULL buffer */
  rf_status home_miss;  /* home_cell of cell -1 or of a cell not home here */
  int counts_frames;    /* counters: decompressions and read_calls per request */
  int counts_messages;  /* counters: two messages per remote fetch (over all ranks) */
} expect;

typedef struct backend {
  const char *name;
  kind k;
  expect x;
  int nprov;                  /* providers this process drives */
  int workers;                /* the render's workers */
  rf_provider *prov[MAXW];
  rf_shm *shm;
  rf_store *store;
  void *mpi;                  /* rf_mpi in the MPI build */
  int violations[WORKERS], max_held[WORKERS]; /* the fake's protocol record, per worker */
} backend;

static rf_volume *vol;
static rf_tf *tf;
static rf_grid want_grid;

static int same_grid(const rf_grid *a, const rf_grid *b) {
  for (int i = 0; i < 3; i++)
    if (a->dims[i] != b->dims[i] || a->spacing[i] != b->spacing[i] || a->ncells[i] != b->ncells[i])
      return 0;
  return a->cell == b->cell && a->ghost == b->ghost && a->cells_total == b->cells_total &&
         a->cell_dim == b->cell_dim && a->cell_values == b->cell_values;
}

/* ---- the cases --------------------------------------------------------- */

/* The table serves cells in the volume's own type (version 2). */
static int typed(const rf_provider_methods *m) {
  return m->version >= 2 && m->cell_type && m->home_ref && m->fetch;
}

/* A cell view copied out packed (D^3 voxels). */
static void pack_view(const rf_cell_ref *r, int D, void *dst) {
  size_t vs = rf_dtype_size(r->dtype), row = (size_t)D * vs;
  char *out = dst;
  for (int k = 0; k < D; k++)
    for (int j = 0; j < D; j++, out += row)
      memcpy(out, (const char *)r->data + (size_t)(k * r->plane_stride + j * r->row_stride) * vs,
             row);
}

/* Collect slot 0: by wait (odd cells) or by polling (even cells). */
static void collect_slot0(const rf_provider_methods *m, void *s, int64_t c) {
  int slot = -1, n = 0;
  if (c % 2) {
    CHECK(m->wait(s, &slot, 1, &n) == RF_OK);
  } else {
    rf_status st = RF_OK;
    for (long spins = 0; n == 0 && st == RF_OK && spins < 100000000L; spins++)
      st = m->poll(s, &slot, 1, &n);
    CHECK(st == RF_OK);
  }
  CHECK(n == 1 && slot == 0);
}

static void case_describe(backend *b) {
  for (int w = 0; w < b->nprov; w++) {
    rf_grid g;
    const rf_provider_methods *m = rf_provider_get_methods(b->prov[w]);
    CHECK(m->describe(rf_provider_state(b->prov[w]), &g) == RF_OK);
    CHECK(same_grid(&g, &want_grid));
  }
}

/* Every cell through provider w: home cells in place, others requested into
 * slot 0 and collected by wait (odd cells) or by polling (even cells). */
static void case_cells(backend *b, int w) {
  rf_provider *p = b->prov[w];
  const rf_provider_methods *m = rf_provider_get_methods(p);
  void *s = rf_provider_state(p);
  const rf_grid *g = &want_grid;
  const rf_volume_info *vi = rf_volume_get_info(vol);
  size_t bytes = g->cell_values * sizeof(float);
  size_t nbytes = g->cell_values * rf_dtype_size(vi->dtype);
  float *want = malloc(bytes), *got = malloc(bytes);
  void *wantn = malloc(nbytes), *gotn = malloc(nbytes), *packed = malloc(nbytes);
  uint64_t requested = 0;
  rf_provider_counters before = {0}, after = {0};
  const int ty = typed(m);
  CHECK(m->request || ty); /* some way to load a cell */
  if (ty) {
    rf_dtype t = 0;
    CHECK(m->cell_type(s, &t) == RF_OK);
    CHECK(t == vi->dtype);
  }
  if (m->counters) CHECK(m->counters(s, &before) == RF_OK);
  for (int64_t c = 0; c < g->cells_total; c++) {
    CHECK(rf_cell_extract(g, vi->dtype, rf_volume_cdata(vol), 0, vi->dims[2], c, want) == RF_OK);
    CHECK(rf_cell_extract_native(g, vi->dtype, rf_volume_cdata(vol), 0, vi->dims[2], c, wantn) ==
          RF_OK);
    if (m->is_home(s, c)) {
      CHECK(m->home_cell || ty);
      if (m->home_cell) {
        const float *home = NULL;
        CHECK(m->home_cell(s, c, &home) == RF_OK);
        CHECK(home && memcmp(home, want, bytes) == 0);
      }
      if (ty) {
        rf_cell_ref r;
        memset(&r, 0, sizeof r);
        CHECK(m->home_ref(s, c, RF_CHANNEL_DATA, &r) == RF_OK);
        CHECK(r.data && r.dtype == vi->dtype);
        pack_view(&r, g->cell_dim, packed);
        CHECK(memcmp(packed, wantn, nbytes) == 0);
      }
      continue;
    }
    if (m->request) { /* version 1: floats */
      memset(got, 0xff, bytes);
      CHECK(m->request(s, c, 0, got) == RF_OK);
      requested++;
      collect_slot0(m, s, c);
      CHECK(memcmp(got, want, bytes) == 0);
      if (m->release) m->release(s, 0); /* optional */
    }
    if (ty) { /* typed: into the buffer, or a view of the back-end's own */
      rf_cell_request q;
      memset(&q, 0, sizeof q);
      memset(gotn, 0xff, nbytes);
      q.cell = c, q.slot = 0, q.channel = RF_CHANNEL_DATA, q.level = 0;
      q.buf = gotn, q.buf_bytes = nbytes;
      CHECK(m->fetch(s, &q) == RF_OK);
      requested++;
      collect_slot0(m, s, c);
      CHECK(q.ref.data && q.ref.dtype == vi->dtype);
      pack_view(&q.ref, g->cell_dim, packed);
      CHECK(memcmp(packed, wantn, nbytes) == 0);
      if (m->release) m->release(s, 0);
    }
  }
  free(wantn);
  free(gotn);
  free(packed);
  if (m->finish) CHECK(m->finish(s) == RF_OK);
  if (m->counters) CHECK(m->counters(s, &after) == RF_OK);
  if (b->x.counts_frames) {
    CHECK(after.decompressions - before.decompressions == requested);
    CHECK(after.read_calls - before.read_calls == requested); /* one frame, one pread */
  }
#ifdef RFT_CONFORMANCE_MPI
  if (b->x.counts_messages) {
    uint64_t mine[2] = {after.messages - before.messages, requested}, all[2];
    MPI_Allreduce(mine, all, 2, MPI_UINT64_T, MPI_SUM, MPI_COMM_WORLD);
    CHECK(all[0] == 2 * all[1]);
  }
#endif
  free(want);
  free(got);
}

static void case_errors(backend *b, int w) {
  rf_provider *p = b->prov[w];
  const rf_provider_methods *m = rf_provider_get_methods(p);
  void *s = rf_provider_state(p);
  float *buf = malloc(want_grid.cell_values * sizeof(float));
  int slots[4], n = -1;
  char msg[256] = "x";
  rf_provider_last_error(p, msg, sizeof msg);
  CHECK(msg[0] == '\0');
  CHECK(m->wait(s, slots, 4, &n) == RF_EPROVIDER);
  if (m->request) {
    CHECK(m->request(s, -1, 1, buf) == b->x.bad_cell);
    CHECK(m->request(s, want_grid.cells_total, 1, buf) == b->x.bad_cell);
    CHECK(m->request(s, 0, 1, NULL) == b->x.null_dst);
  }
  if (typed(m)) {
    rf_cell_request q;
    memset(&q, 0, sizeof q);
    q.slot = 1, q.buf = buf, q.buf_bytes = want_grid.cell_values * sizeof(float);
    q.cell = -1;
    CHECK(m->fetch(s, &q) == b->x.bad_cell);
    q.cell = want_grid.cells_total;
    CHECK(m->fetch(s, &q) == b->x.bad_cell);
    q.cell = 0, q.channel = RF_CHANNEL_LIGHT; /* no back-end keeps light cells yet */
    CHECK(m->fetch(s, &q) == RF_ENOTSUP);
    q.channel = RF_CHANNEL_DATA, q.level = 1; /* nor levels through fetch */
    CHECK(m->fetch(s, &q) == RF_ENOTSUP);
    rf_cell_ref r;
    CHECK(m->home_ref(s, -1, RF_CHANNEL_DATA, &r) == b->x.home_miss);
    for (int64_t c = 0; c < want_grid.cells_total; c++)
      if (!m->is_home(s, c)) {
        CHECK(m->home_ref(s, c, RF_CHANNEL_DATA, &r) == b->x.home_miss);
        break;
      }
    CHECK(m->wait(s, slots, 4, &n) == RF_EPROVIDER); /* nothing refused is in flight */
  }
  if (m->home_cell) { /* optional where no cell is home (the fake) */
    const float *home;
    CHECK(m->home_cell(s, -1, &home) == b->x.home_miss);
    for (int64_t c = 0; c < want_grid.cells_total; c++)
      if (!m->is_home(s, c)) {
        CHECK(m->home_cell(s, c, &home) == b->x.home_miss);
        break;
      }
  }
  CHECK(rf_provider_control(p, CTL_UNKNOWN, NULL) == RF_ENOTSUP);
  strcpy(msg, "x");
  rf_provider_last_error(p, msg, sizeof msg);
  CHECK(msg[0] == '\0'); /* refused calls are not failures of the back-end */
  free(buf);
}

typedef struct view {
  double az, el;
  int width, height;
  rf_projection proj;
} view;

static const view views[] = {
    {0, 0, 33, 17, RF_PROJECTION_PARALLEL},    {90, 0, 17, 33, RF_PROJECTION_PARALLEL},
    {180, 0, 33, 17, RF_PROJECTION_PARALLEL},  {270, 0, 32, 24, RF_PROJECTION_PARALLEL},
    {30, 89, 33, 17, RF_PROJECTION_PARALLEL},  {200, -89, 21, 19, RF_PROJECTION_PARALLEL},
    {45, 20, 31, 25, RF_PROJECTION_PERSPECTIVE}, {300, -89, 19, 21, RF_PROJECTION_PERSPECTIVE},
};
#define NVIEWS (sizeof views / sizeof views[0])

static void view_settings(const view *v, int workers, rf_render_settings *s) {
  rf_render_settings_default(s);
  s->tf = tf, s->width = v->width, s->height = v->height, s->frames = 1, s->step = 0.5;
  s->camera.azimuth = v->az, s->camera.elevation = v->el, s->camera.projection = v->proj;
  s->camera.fov = 40, s->cache_cells = 4, s->stripe = 4, s->workers = workers, s->seed = 3;
}

/* NULL where this rank holds no image (MPI ranks other than 0). */
static rf_image *render(backend *b, const rf_render_settings *s) {
  rf_image *img = NULL;
  rf_worker_stats pw[MAXW];
#ifdef RFT_CONFORMANCE_MPI
  char err[256] = "";
  if (g_rank == 0) CHECK(rf_image_create(&img, s->width, s->height, s->frames) == RF_OK);
  rf_status st = rf_mpi_render(b->mpi, s, img, pw, err, sizeof err);
  if (st != RF_OK) fprintf(stderr, "rank %d: %s: %s\n", g_rank, rf_status_name(st), err);
  CHECK(st == RF_OK);
#else
  CHECK(rf_image_create(&img, s->width, s->height, s->frames) == RF_OK);
  CHECK(rf_render_threads(s, b->prov, img, pw) == RF_OK);
#endif
  return img;
}

static void case_images(backend *b) {
  for (size_t i = 0; i < NVIEWS; i++) {
    rf_render_settings s;
    view_settings(&views[i], b->workers, &s);
    rf_image *img = render(b, &s);
    if (img) {
      rf_image *ref = NULL;
      CHECK(rf_image_create(&ref, s.width, s.height, s.frames) == RF_OK);
      CHECK(rf_render_reference(&s, vol, ref) == RF_OK);
      CHECK(rft_coverage(ref) > 1.0);
      if (!rft_same_image(img, ref))
        fprintf(stderr, "%s: view %zu (az %g el %g %dx%d) differs from the reference\n", b->name,
                i, views[i].az, views[i].el, views[i].width, views[i].height);
      CHECK(rft_same_image(img, ref));
      rf_image_close(&ref);
      rf_image_close(&img);
    }
  }
}

#ifndef RFT_CONFORMANCE_MPI
static void run_cases(backend *b) {
  case_describe(b);
  for (int w = 0; w < b->nprov; w++) case_cells(b, w);
  case_images(b);
  for (int w = 0; b->k == FAKE && w < WORKERS; w++)
    assert_int_equal(b->violations[w], 0); /* the engine kept the protocol */
  for (int w = 0; w < b->nprov; w++) case_errors(b, w);
}
#endif

/* ---- the back-ends ----------------------------------------------------- */

static void close_backend(backend *b) {
  for (int w = 0; w < b->nprov; w++) rf_provider_close(&b->prov[w]);
  if (b->shm) rf_shm_close(&b->shm);
  if (b->store) rf_store_close(&b->store);
#ifdef RFT_CONFORMANCE_MPI
  if (b->mpi) rf_mpi_close((rf_mpi **)&b->mpi);
#endif
}

static rf_status fixture(void) {
  double lo, hi;
  vol = rft_volume(NX, NY, NZ, RF_DTYPE_UINT16, 1.0);
  if (!vol || rf_tf_parse("ramp:0.1,0.8,0.7", &tf, NULL, 0) != RF_OK) return RF_EINVAL;
  rf_volume_minmax(vol, &lo, &hi);
  if (rf_tf_set_range(tf, lo, hi) != RF_OK || rf_tf_prepare(tf, 0.5) != RF_OK) return RF_EINVAL;
  return rf_grid_init(&want_grid, rf_volume_get_info(vol), CELL);
}

#ifndef RFT_CONFORMANCE_MPI


static void open_backend(backend *b, kind k) {
  memset(b, 0, sizeof *b);
  b->k = k;
  b->nprov = b->workers = WORKERS;
  assert_int_equal(rf_shm_create(&b->shm, vol, CELL, WORKERS, 3), RF_OK);
  for (int w = 0; w < WORKERS; w++) {
    if (k == SHM) {
      rf_shm_config c = {b->shm, w};
      assert_int_equal(rf_provider_open(&b->prov[w], &rf_shm_methods, &c), RF_OK);
    } else if (k == FAKE) {
      fake_config c = {b->shm, 17 + (uint64_t)w, 3, 0, &b->violations[w], &b->max_held[w], NULL};
      assert_int_equal(rf_provider_open(&b->prov[w], &fake_methods, &c), RF_OK);
    } else {
      if (!b->store) {
        const char *path = rft_path("conformance.rfb");
        assert_int_equal(rft_store(path, vol, CELL, 2), RF_OK);
        assert_int_equal(rf_store_open(&b->store, path, NULL, NULL, 0), RF_OK);
      }
      rf_disk_config c;
      rf_disk_config_default(&c);
      c.store = b->store;
      c.io_threads = 2;
      assert_int_equal(rf_provider_open(&b->prov[w], &rf_disk_methods, &c), RF_OK);
    }
  }
  b->name = rf_provider_name(b->prov[0]);
}

/* What each back-end answers: every real one refuses a cell that is not
 * home with RF_EINVAL, as mpi does (the test's fake says RF_OK). */
static const struct {
  kind k;
  const char *name;
  expect x;
} backends[] = {
    {SHM, "shm", {RF_EINVAL, RF_EINVAL, RF_EINVAL, 0, 0}},
    {DISK, "disk", {RF_EINVAL, RF_EINVAL, RF_EINVAL, 1, 0}},
    {FAKE, "fake", {RF_EINVAL, RF_EINVAL, RF_OK, 0, 0}},
};

static void conformance(void **state) {
  size_t i = (size_t)(uintptr_t)*state;
  backend b;
  open_backend(&b, backends[i].k);
  b.x = backends[i].x;
  assert_string_equal(b.name, backends[i].name);
  run_cases(&b);
  close_backend(&b);
}

static int setup(void **state) {
  if (rft_setup(state) != 0) return -1;
  return fixture() == RF_OK ? 0 : -1;
}

static int teardown(void **state) {
  rf_tf_close(&tf);
  rf_volume_close(&vol);
  return rft_teardown(state);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      {"conformance_shm", conformance, NULL, NULL, (void *)(uintptr_t)0},
      {"conformance_disk", conformance, NULL, NULL, (void *)(uintptr_t)1},
      {"conformance_fake", conformance, NULL, NULL, (void *)(uintptr_t)2},
  };
  return cmocka_run_group_tests(tests, setup, teardown);
}

#else /* RFT_CONFORMANCE_MPI */

/* The raw volume file each rank reads its home cells from. */
static int write_raw(const char *path) {
  FILE *f = fopen(path, "wb");
  if (!f) return -1;
  size_t n = (size_t)NX * NY * NZ;
  size_t put = fwrite(rf_volume_cdata(vol), 2, n, f);
  return fclose(f) == 0 && put == n ? 0 : -1;
}

int main(int argc, char **argv) {
  rft_mpi_init(&argc, &argv);
  char path[256] = "", err[256] = "";
  CHECK(fixture() == RF_OK);
  if (g_rank == 0) {
    snprintf(path, sizeof path, "/tmp/rf-conformance-%d.raw", (int)getpid());
    CHECK(write_raw(path) == 0);
  }
  MPI_Bcast(path, sizeof path, MPI_CHAR, 0, MPI_COMM_WORLD);
  backend b;
  memset(&b, 0, sizeof b);
  b.k = MPI;
  b.x = (expect){RF_EINVAL, RF_EINVAL, RF_EINVAL, 0, 1};
  b.nprov = 1;
  b.workers = g_size;
  rf_mpi_settings ms;
  rft_mpi_raw_settings(&ms, path, vol, CELL);
  ms.seed = 3;
  rf_mpi *m = NULL;
  CHECK(rf_mpi_create(&m, &ms, err, sizeof err) == RF_OK);
  if (m) {
    b.mpi = m;
    rf_mpi_config c = {m};
    CHECK(rf_provider_open(&b.prov[0], &rf_mpi_methods, &c) == RF_OK);
    b.name = rf_provider_name(b.prov[0]);
    CHECK(strcmp(b.name, "mpi") == 0);
    case_describe(&b);
    case_cells(&b, 0);
    case_errors(&b, 0);
    rf_provider_close(&b.prov[0]);
    b.nprov = 0;
    case_images(&b);
    close_backend(&b);
  }
  rf_tf_close(&tf);
  rf_volume_close(&vol);
  const char *files[] = {path};
  return rft_mpi_end(files, 1);
}

#endif
