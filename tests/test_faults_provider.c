/* Fault injection on the cell-provider side: a peer that fails at its N-th
 * request (every N, every traversal, one worker or several), a very slow
 * peer, disk reads that fail or come back short inside the I/O threads, and
 * allocation failures at every allocation of the shm/disk provider paths,
 * the render and the store writer. Each ends with the cause's status, no
 * hang (the test timeout), no protocol violation, no leak (ASan in CI), and
 * a writer leaves no file behind. Also the regressions of the bugs these
 * runs found (shm poll before any request; the writer's double close).
 */
#include "fault.h"

#include <fcntl.h>
#include <pthread.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <cmocka.h>

#include "disk/rf_disk.h"
#include "rf_test_util.h"
#include "fake_provider.h"

static rf_volume *vol;
static rf_tf *tf;
static char store[600];

static int setup(void **state) {
  (void)state;
  vol = rft_volume(20, 18, 22, RF_DTYPE_UINT16, 1.0);
  if (!vol || rf_tf_parse("ramp:0.05,0.8,0.9", &tf, NULL, 0) != RF_OK) return -1;
  double lo, hi;
  rf_volume_minmax(vol, &lo, &hi);
  rf_tf_set_range(tf, lo, hi);
  if (rf_tf_prepare(tf, 0.6) != RF_OK) return -1;
  if (rft_scratch_open("faults") != 0) return -1;
  snprintf(store, sizeof store, "%s/v.rfb", rft_dir);
  return rft_store(store, vol, 6, 2) == RF_OK ? 0 : -1;
}

static int teardown(void **state) {
  (void)state;
  fault_install(NULL);
  rf_volume_close(&vol);
  rf_tf_close(&tf);
  rft_scratch_close();
  return 0;
}

static void settings(rf_render_settings *s, rf_traversal t, int workers) {
  rf_render_settings_default(s);
  s->tf = tf, s->traversal = t, s->workers = workers;
  s->width = 24, s->height = 20, s->frames = 2, s->rotate = 7, s->step = 0.6;
  s->cache_cells = 3, s->stripe = 4;
}

/* Render with one fake provider per worker; worker `failing` fails its
 * fail_at-th request. */
static rf_status render_fake(const rf_render_settings *s, int failing, int fail_at, int delay,
                             rf_image **img, rf_worker_stats *pw, int *violations) {
  rf_shm *shm = NULL;
  rf_provider *pv[4] = {0};
  int held[4] = {0};
  rf_status st = rf_shm_create(&shm, vol, 6, 1, 1);
  for (int w = 0; st == RF_OK && w < s->workers; w++) {
    fake_config c = {shm, 11u + (uint64_t)w, delay, w == failing ? fail_at : 0, violations,
                     &held[w], NULL};
    st = rf_provider_open(&pv[w], &fake_methods, &c);
  }
  if (st == RF_OK) st = rf_image_create(img, s->width, s->height, s->frames);
  if (st == RF_OK) st = rf_render_threads(s, pv, *img, pw);
  for (int w = 0; w < 4; w++) rf_provider_close(&pv[w]);
  rf_shm_close(&shm);
  for (int w = 0; w < s->workers; w++)
    if (held[w] > s->cache_cells) (*violations)++;
  return st;
}

/* A peer that fails at its N-th request, for every N up to the run's
 * fetches, in every traversal, with one and with three workers: the render
 * returns the peer's RF_EIO (never a hang, never another status). */
static void test_failing_peer_every_request(void **state) {
  (void)state;
  for (int t = 0; t < 4; t++)
    for (int workers = 1; workers <= 3; workers += 2) {
      rf_render_settings s;
      rf_worker_stats pw[4];
      rf_image *img = NULL;
      int bad = 0;
      settings(&s, (rf_traversal)t, workers);
      assert_int_equal(render_fake(&s, -1, 0, 2, &img, pw, &bad), RF_OK);
      rf_image_close(&img);
      long fetches = (long)pw[workers - 1].fetches;
      assert_true(fetches > 10);
      for (long n = 1; n <= fetches; n += n < 24 ? 1 : 1 + fetches / 16) {
        rf_status st = render_fake(&s, workers - 1, (int)n, 2, &img, pw, &bad);
        if (st != RF_EIO)
          fail_msg("traversal %d, %d workers, fail at request %ld: %s", t, workers, n,
                   rf_status_name(st));
        rf_image_close(&img);
      }
      assert_int_equal(bad, 0);
    }
}

/* The same with shadows: the workers split the light sweep and wait for
 * each other's segments, so a worker failing at any request (in its light
 * sweep or in its eye sweep), whichever worker it is, must still end the
 * render with RF_EIO at every worker, never a hang. */
static void test_failing_peer_shadows(void **state) {
  (void)state;
  for (int t = 0; t < 4; t += 3)
    for (int failing = 0; failing < 3; failing++) {
      rf_render_settings s;
      rf_worker_stats pw[4];
      rf_image *img = NULL;
      int bad = 0;
      settings(&s, (rf_traversal)t, 3);
      s.shadows = 1;
      assert_int_equal(render_fake(&s, -1, 0, 2, &img, pw, &bad), RF_OK);
      rf_image_close(&img);
      long fetches = (long)(pw[failing].fetches + pw[failing].light_fetches);
      assert_true(pw[failing].light_fetches > 0);
      for (long n = 1; n <= fetches; n += n < 16 ? 1 : 1 + fetches / 12) {
        rf_status st = render_fake(&s, failing, (int)n, 2, &img, pw, &bad);
        if (st != RF_EIO)
          fail_msg("shadows, traversal %d, worker %d fails at request %ld: %s", t, failing, n,
                   rf_status_name(st));
        rf_image_close(&img);
      }
      assert_int_equal(bad, 0);
    }
}

/* A slow peer (arrivals up to 300 polls late) changes nothing. */
static void test_slow_peer(void **state) {
  (void)state;
  rf_render_settings s;
  settings(&s, RF_TRAVERSAL_RAYFRONT, 2);
  rf_image *fast = NULL, *slow = NULL;
  rf_worker_stats pa[4], pb[4];
  int bad = 0;
  assert_int_equal(render_fake(&s, -1, 0, 0, &fast, pa, &bad), RF_OK);
  assert_int_equal(render_fake(&s, -1, 0, 300, &slow, pb, &bad), RF_OK);
  assert_true(rft_same_image(fast, slow));
  for (int w = 0; w < 2; w++) {
    assert_int_equal(pa[w].fetches, pb[w].fetches);
    assert_int_equal(pb[w].refetches, 0);
  }
  assert_int_equal(bad, 0);
  rf_image_close(&fast);
  rf_image_close(&slow);
}

/* ---- disk reads failing inside the I/O threads ---- */
static atomic_long reads_left;
static atomic_int read_mode; /* 0 EIO, 1 end of file, 2 ECORRUPT-like garbage */

static ssize_t failing_pread(int fd, void *b, size_t n, off_t off) {
  if (atomic_fetch_sub(&reads_left, 1) == 0) {
    if (atomic_load(&read_mode) == 0) {
      errno = EIO;
      return -1;
    }
    if (atomic_load(&read_mode) == 1) return 0;
    ssize_t r = pread(fd, b, n, off);
    if (r > 0) ((uint8_t *)b)[r / 2] ^= 0x40;
    return r;
  }
  return pread(fd, b, n, off);
}

static rf_status render_disk(const rf_render_settings *s, long fail_read, int mode,
                             rf_image **img) {
  rf_store_io io = {0};
  io.pread = failing_pread;
  rf_store_open_settings os;
  rf_store_open_settings_default(&os);
  os.io = &io;
  rf_store *d = NULL;
  rf_provider *pv[4] = {0};
  rf_worker_stats pw[4];
  atomic_store(&reads_left, -1); /* open reads never fail here */
  rf_status st = rf_store_open(&d, store, &os, NULL, 0);
  for (int w = 0; st == RF_OK && w < s->workers; w++) {
    rf_disk_config c;
    rf_disk_config_default(&c);
    c.store = d;
    c.io_threads = 2;
    st = rf_provider_open(&pv[w], &rf_disk_methods, &c);
  }
  if (st == RF_OK) st = rf_image_create(img, s->width, s->height, s->frames);
  atomic_store(&read_mode, mode);
  atomic_store(&reads_left, fail_read);
  if (st == RF_OK) st = rf_render_threads(s, pv, *img, pw);
  atomic_store(&reads_left, -1);
  if (st != RF_OK) {
    char line[512];
    rf_store_last_error(d, line, sizeof line);
    if (!strstr(line, "cell")) fail_msg("no cell named in the store's error line: '%s'", line);
  }
  for (int w = 0; w < 4; w++) rf_provider_close(&pv[w]);
  rf_store_close(&d);
  return st;
}

static void test_disk_read_faults_mid_render(void **state) {
  (void)state;
  const rf_status want[] = {RF_EIO, RF_ETRUNC, RF_ECORRUPT};
  for (int t = 0; t < 4; t += 3)
    for (int mode = 0; mode < 3; mode++)
      for (long k = 0; k < 40; k += 1 + k / 4) {
        rf_render_settings s;
        rf_image *img = NULL;
        settings(&s, (rf_traversal)t, 2);
        rf_status st = render_disk(&s, k, mode, &img);
        if (st != want[mode])
          fail_msg("traversal %d, read %ld fails (mode %d): %s, want %s", t, k, mode,
                   rf_status_name(st), rf_status_name(want[mode]));
        rf_image_close(&img);
      }
}

/* ---- allocation failures ---- */

/* Run op with the n-th allocation failing, for n = 1, 2, ... until a run
 * makes no failing call; every failing run must return RF_ENOMEM (or, where
 * listed, another status a caller can act on). Returns the runs made. */
typedef rf_status (*alloc_op)(void *user);

static long every_allocation(alloc_op op, void *user, long max, int sticky) {
  long n;
  for (n = 1; n < max; n++) {
    fault_plan p;
    fault_plan_none(&p);
    p.alloc_fail_at = n;
    p.alloc_sticky = sticky;
    fault_install(&p);
    rf_status st = op(user);
    long injected = fault_injected();
    fault_install(NULL);
    if (injected == 0) {
      assert_int_equal(st, RF_OK);
      return n;
    }
    if (st != RF_ENOMEM && st != RF_ETHREAD)
      fail_msg("allocation %ld failed: got %s, want RF_ENOMEM", n, rf_status_name(st));
  }
  fail_msg("more than %ld allocations", max);
  return n;
}

static rf_status op_render_shm(void *user) {
  const rf_render_settings *s = user;
  rf_image *img = NULL;
  rf_status st = rft_render_shm(vol, s, 6, &img, NULL, NULL);
  rf_image_close(&img);
  return st;
}

static rf_status op_render_disk(void *user) {
  const rf_render_settings *s = user;
  rf_store *d = NULL;
  rf_provider *pv[4] = {0};
  rf_image *img = NULL;
  rf_worker_stats pw[4];
  rf_status st = rf_store_open(&d, store, NULL, NULL, 0);
  for (int w = 0; st == RF_OK && w < s->workers; w++) {
    rf_disk_config c;
    rf_disk_config_default(&c);
    c.store = d;
    st = rf_provider_open(&pv[w], &rf_disk_methods, &c);
  }
  if (st == RF_OK) st = rf_image_create(&img, s->width, s->height, s->frames);
  if (st == RF_OK) st = rf_render_threads(s, pv, img, pw);
  for (int w = 0; w < 4; w++) rf_provider_close(&pv[w]);
  rf_image_close(&img);
  rf_store_close(&d);
  return st;
}

static rf_status op_write_store(void *user) {
  (void)user;
  char path[700];
  snprintf(path, sizeof path, "%s/w.rfb", rft_dir);
  rf_store_writer_settings ws;
  rf_store_writer_settings_default(&ws);
  ws.cell = 5;
  ws.threads = 2;
  rf_status st = rf_store_write_volume(path, vol, &ws, NULL, 0);
  /* Nothing but the finished store may be left: the temporary never. */
  int n = rft_count_files(rft_dir);
  if (n != (st == RF_OK ? 2 : 1)) fail_msg("%d files in %s after %s", n, rft_dir, rf_status_name(st));
  if (st == RF_OK) unlink(path);
  return st;
}

static void test_alloc_failures_render(void **state) {
  (void)state;
  for (int t = 0; t < 4; t += 3) {
    rf_render_settings s;
    settings(&s, (rf_traversal)t, 2);
    assert_true(every_allocation(op_render_shm, &s, 5000, 0) > 10);
    assert_true(every_allocation(op_render_disk, &s, 5000, 0) > 10);
    /* From the first failure on, every allocation fails (a full heap). */
    assert_true(every_allocation(op_render_disk, &s, 5000, 1) > 10);
    /* shadows: an allocation failing at one worker of a shared light sweep */
    s.shadows = 1;
    assert_true(every_allocation(op_render_shm, &s, 5000, 0) > 10);
    assert_true(every_allocation(op_render_disk, &s, 5000, 1) > 10);
  }
}

static void test_alloc_failures_store_writer(void **state) {
  (void)state;
  assert_true(every_allocation(op_write_store, NULL, 5000, 0) > 10);
}

/* ---- regressions ---- */

/* shm: poll and wait before any request (UBSan: memcpy from NULL). */
static void test_shm_poll_before_request(void **state) {
  (void)state;
  rf_shm *shm = NULL;
  rf_provider *p = NULL;
  assert_int_equal(rf_shm_create(&shm, vol, 6, 2, 1), RF_OK);
  rf_shm_config c = {shm, 1};
  assert_int_equal(rf_provider_open(&p, &rf_shm_methods, &c), RF_OK);
  const rf_provider_methods *m = rf_provider_get_methods(p);
  int slots[4], n = -1;
  assert_int_equal(m->poll(rf_provider_state(p), slots, 4, &n), RF_OK);
  assert_int_equal(n, 0);
  assert_int_equal(m->wait(rf_provider_state(p), slots, 4, &n), RF_EPROVIDER);
  rf_provider_close(&p);
  rf_shm_close(&shm);
}

/* The writer's close failing (EIO at close, as NFS reports a lost write)
 * fails the write and never closes the descriptor a second time. */
static int closes[1024];
static int fail_close_fd = -1;

static int counting_open(const char *path, int flags, mode_t mode) {
  int fd = open(path, flags, mode);
  if (fd >= 0 && fd < 1024) closes[fd] = 0;
  if (fd >= 0 && (flags & O_CREAT)) fail_close_fd = fd;
  return fd;
}

static int failing_close(int fd) {
  if (fd >= 0 && fd < 1024 && closes[fd]++ > 0) {
    errno = EBADF;
    return -1; /* do not close: the number may belong to someone else now */
  }
  int r = close(fd);
  if (fd == fail_close_fd) {
    errno = EIO;
    return -1;
  }
  return r;
}

static void test_writer_close_failure(void **state) {
  (void)state;
  char path[700], err[512];
  snprintf(path, sizeof path, "%s/c.rfb", rft_dir);
  rf_store_io io = {0};
  io.open = counting_open;
  io.close = failing_close;
  rf_store_writer_settings ws;
  rf_store_writer_settings_default(&ws);
  ws.cell = 6;
  ws.io = &io;
  memset(closes, 0, sizeof closes);
  assert_int_equal(rf_store_write_volume(path, vol, &ws, err, sizeof err), RF_EWRITE);
  assert_non_null(strstr(err, "Input/output error"));
  assert_true(fail_close_fd >= 0);
  for (int fd = 0; fd < 1024; fd++)
    if (closes[fd] > 1) fail_msg("descriptor %d closed %d times", fd, closes[fd]);
  assert_int_equal(rft_count_files(rft_dir), 1); /* the fixture's store only */
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_shm_poll_before_request),
      cmocka_unit_test(test_writer_close_failure),
      cmocka_unit_test(test_failing_peer_every_request),
      cmocka_unit_test(test_failing_peer_shadows),
      cmocka_unit_test(test_slow_peer),
      cmocka_unit_test(test_disk_read_faults_mid_render),
      cmocka_unit_test(test_alloc_failures_render),
      cmocka_unit_test(test_alloc_failures_store_writer),
  };
  return cmocka_run_group_tests(tests, setup, teardown);
}
