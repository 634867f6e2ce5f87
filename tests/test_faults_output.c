/* Fault injection on the library's own output files: PNG frames, the stats
 * JSON and NRRD volumes go through rf__out_open/commit and the rf__sys
 * seam (tests/fault.h). Whatever fails -- ENOSPC or EIO after any number of
 * bytes, fsync, close, rename, creating the temporary, any allocation -- the
 * call returns a clear status with a line naming the file and the cause,
 * nothing appears at the destination (a file already there is untouched),
 * no temporary is left beside it, and nothing leaks (ASan in CI).
 */
#include "fault.h"

#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <sys/stat.h>
#include <sys/sysmacros.h>
#include <cmocka.h>

#define RFT_TAG "faults"
#include "rf_test_util.h"

#include <jansson.h>

#include "rayfront/rayfront.h"

static int teardown(void **state) {
  (void)state;
  fault_install(NULL);
  rft_scratch_close();
  return 0;
}

/* ---- the writers under test, each as one call ---- */

typedef struct writer {
  const char *name, *file;
  rf_status (*write)(const char *path, char *err, size_t len);
} writer;

static float *rgba;
enum { W = 37, H = 23 };

static rf_status write_png(const char *path, char *err, size_t len) {
  return rf_rgba_write_png(rgba, W, H, path, err, len);
}

static rf_status write_stats(const char *path, char *err, size_t len) {
  rf_worker_stats pw[3];
  memset(pw, 0, sizeof pw);
  for (int w = 0; w < 3; w++) pw[w].rays = 100u + (uint64_t)w, pw[w].render_s = 0.5;
  rf_run_info run = {"shm", "rayfront", 3, 2, 64, 16, 4096, W, H, 1.25, 0, 0, 0};
  return rf_stats_write_json(path, &run, pw, 3, err, len);
}

static rf_volume *vol;

static rf_status write_nrrd(const char *path, char *err, size_t len) {
  return rf_volume_write_nrrd(vol, path, err, len);
}

static const writer writers[] = {
    {"png", "out.png", write_png},
    {"stats", "stats.json", write_stats},
    {"nrrd", "vol.nrrd", write_nrrd},
};
#define NWRITERS (sizeof writers / sizeof writers[0])

static int fixtures(void **state) {
  if (rft_setup(state)) return -1;
  rgba = malloc(sizeof(float) * W * H * 4);
  for (int i = 0; i < W * H * 4; i++) rgba[i] = (float)((i * 7919) % 1000) / 999.0f;
  rf_volume_info in = {{40, 30, 20}, {1, 1, 2}, RF_DTYPE_UINT16}; /* 48000 bytes */
  if (rf_volume_create(&vol, &in) != RF_OK) return -1;
  uint16_t *d = rf_volume_data(vol);
  for (int i = 0; i < 40 * 30 * 20; i++) d[i] = (uint16_t)(i * 2654435761u >> 16);
  return 0;
}

static int free_fixtures(void **state) {
  free(rgba);
  rf_volume_close(&vol);
  return teardown(state);
}

static void path_of(const writer *w, char *p, size_t n) { snprintf(p, n, "%s/%s", rft_dir, w->file); }

static long file_size(const char *p) {
  struct stat st;
  return stat(p, &st) == 0 ? (long)st.st_size : -1;
}

/* After a failure: a status, a line naming the file and want (if not NULL),
 * and an empty directory. */
static void check_clean_failure(const writer *w, rf_status s, rf_status want_status,
                                const char *err, const char *want) {
  char path[512], first[256];
  path_of(w, path, sizeof path);
  if (s != want_status)
    fail_msg("%s: got %s, want %s (%s)", w->name, rf_status_name(s), rf_status_name(want_status),
             err);
  if (!strstr(err, path)) fail_msg("%s: error line does not name the file: %s", w->name, err);
  if (want && !strstr(err, want)) fail_msg("%s: error line lacks '%s': %s", w->name, want, err);
  int n = fault_dir_entries(rft_dir, first, sizeof first);
  if (n != 0) fail_msg("%s: %d file(s) left after a failed write, e.g. %s", w->name, n, first);
}

/* The size of a good write, and the directory left empty again. */
static long good_size(const writer *w) {
  char path[512], err[512] = "";
  path_of(w, path, sizeof path);
  fault_install(NULL);
  assert_int_equal(w->write(path, err, sizeof err), RF_OK);
  long n = file_size(path);
  assert_true(n > 0);
  unlink(path);
  return n;
}

/* ENOSPC and EIO after every interesting byte count: 0, 1, a stdio buffer's
 * worth, the middle, one short of the end. */
static void test_write_errors_every_offset(void **state) {
  (void)state;
  const int errs[] = {ENOSPC, EIO};
  for (size_t k = 0; k < NWRITERS; k++) {
    const writer *w = &writers[k];
    long size = good_size(w);
    const long budgets[] = {0, 1, 100, 4095, 4096, 4097, size / 2, size - 1};
    for (size_t e = 0; e < 2; e++)
      for (size_t b = 0; b < sizeof budgets / sizeof budgets[0]; b++) {
        if (budgets[b] >= size) continue;
        char path[512], err[512] = "";
        fault_plan p;
        fault_plan_none(&p);
        p.write_budget = budgets[b];
        p.write_errno = errs[e];
        fault_install(&p);
        path_of(w, path, sizeof path);
        rf_status s = w->write(path, err, sizeof err);
        fault_install(NULL);
        assert_true(fault_injected() >= 0);
        check_clean_failure(w, s, RF_EWRITE, err, NULL);
        /* The cause reaches the user. */
        if (!strstr(err, strerror(errs[e])))
          fail_msg("%s: budget %ld: '%s' does not say '%s'", w->name, budgets[b], err,
                   strerror(errs[e]));
      }
  }
}

/* fsync, close, rename and creating the temporary. */
static void test_commit_failures(void **state) {
  (void)state;
  for (size_t k = 0; k < NWRITERS; k++) {
    const writer *w = &writers[k];
    for (int what = 0; what < 4; what++) {
      char path[512], err[512] = "";
      fault_plan p;
      fault_plan_none(&p);
      int e = what == 0 ? EIO : what == 1 ? EDQUOT : what == 2 ? EXDEV : EACCES;
      if (what == 0) p.fsync_errno = e;
      if (what == 1) p.close_errno = e;
      if (what == 2) p.rename_errno = e;
      if (what == 3) p.fopen_errno = e;
      fault_install(&p);
      path_of(w, path, sizeof path);
      rf_status s = w->write(path, err, sizeof err);
      fault_install(NULL);
      if (fault_injected() != 1)
        fail_msg("%s: fault %d injected %ld times (%s: %s)", w->name, what, fault_injected(),
                 rf_status_name(s), err);
      check_clean_failure(w, s, RF_EWRITE, err, strerror(e));
      if (what == 3) assert_non_null(strstr(err, "cannot create"));
    }
  }
}

/* A failed write leaves an existing destination exactly as it was. */
static void test_existing_file_untouched(void **state) {
  (void)state;
  for (size_t k = 0; k < NWRITERS; k++) {
    const writer *w = &writers[k];
    char path[512], err[512] = "";
    path_of(w, path, sizeof path);
    FILE *f = fopen(path, "wb");
    assert_non_null(f);
    fputs("precious\n", f);
    fclose(f);
    for (int what = 0; what < 3; what++) {
      fault_plan p;
      fault_plan_none(&p);
      if (what == 0) p.write_budget = 10;
      if (what == 1) p.fsync_errno = EIO;
      if (what == 2) p.rename_errno = EIO;
      fault_install(&p);
      assert_int_equal(w->write(path, err, sizeof err), RF_EWRITE);
      fault_install(NULL);
      char buf[64] = "";
      f = fopen(path, "rb");
      assert_non_null(f);
      assert_non_null(fgets(buf, sizeof buf, f));
      fclose(f);
      assert_string_equal(buf, "precious\n");
      assert_int_equal(fault_dir_entries(rft_dir, NULL, 0), 1);
    }
    unlink(path);
  }
}

/* jansson's allocations go through the same failing allocator. */
static void *json_fault_malloc(size_t n) { return fault_malloc(n); }

/* Allocation failure at every allocation the write makes, in turn, until
 * one run makes no failing call: RF_ENOMEM, clean directory. */
static void test_alloc_failures(void **state) {
  (void)state;
  json_set_alloc_funcs(json_fault_malloc, free);
  for (size_t k = 0; k < NWRITERS; k++) {
    const writer *w = &writers[k];
    long n;
    for (n = 1; n < 10000; n++) {
      char path[512], err[512] = "";
      fault_plan p;
      fault_plan_none(&p);
      p.alloc_fail_at = n;
      fault_install(&p);
      path_of(w, path, sizeof path);
      rf_status s = w->write(path, err, sizeof err);
      long injected = fault_injected();
      fault_install(NULL);
      if (injected == 0) {
        assert_int_equal(s, RF_OK);
        unlink(path);
        break;
      }
      check_clean_failure(w, s, RF_ENOMEM, err, "out of memory");
    }
    assert_true(n > 1); /* at least one allocation was made and failed */
  }
  json_set_alloc_funcs(malloc, free);
}

/* A destination in a missing directory, or one that is a directory. */
static void test_bad_destinations(void **state) {
  (void)state;
  for (size_t k = 0; k < NWRITERS; k++) {
    const writer *w = &writers[k];
    char path[512], err[512] = "";
    snprintf(path, sizeof path, "%s/no/such/dir/%s", rft_dir, w->file);
    assert_int_equal(w->write(path, err, sizeof err), RF_EWRITE);
    assert_non_null(strstr(err, "No such file or directory"));
    snprintf(path, sizeof path, "%s/adir", rft_dir);
    assert_int_equal(mkdir(path, 0755), 0);
    assert_int_equal(w->write(path, err, sizeof err), RF_EWRITE);
    assert_non_null(strstr(err, "Is a directory"));
    assert_int_equal(rmdir(path), 0);
    assert_int_equal(fault_dir_entries(rft_dir, NULL, 0), 0);
  }
}

/* A file or symlink already at a temporary's name is never written
 * through: the temporary is created exclusively and the next name taken. */
static char last_tmp[600];
static FILE *recording_fopen(const char *p, const char *mode) {
  snprintf(last_tmp, sizeof last_tmp, "%s", p);
  return fopen(p, mode);
}

static void test_stale_temporary_untouched(void **state) {
  (void)state;
  char victim[512], link[700], path[512], err[512];
  snprintf(victim, sizeof victim, "%s/victim", rft_dir);
  FILE *f = fopen(victim, "wb");
  assert_non_null(f);
  fputs("keep\n", f);
  fclose(f);
  path_of(&writers[0], path, sizeof path);
  /* Learn the name the last write used, then plant symlinks under the next
   * 20 names this process would take. */
  rf__sys rec = {0};
  rec.fopen = recording_fopen;
  rf__sys_set(&rec);
  assert_int_equal(writers[0].write(path, err, sizeof err), RF_OK);
  unsigned n0 = (unsigned)strtoul(strrchr(last_tmp, '.') + 1, NULL, 10);
  for (unsigned n = n0 + 1; n <= n0 + 20; n++) {
    assert_int_equal(rf__tmp_name(path, n, link, sizeof link), 0);
    assert_int_equal(symlink(victim, link), 0);
  }
  assert_int_equal(writers[0].write(path, err, sizeof err), RF_OK);
  rf__sys_set(NULL);
  assert_int_equal(strtoul(strrchr(last_tmp, '.') + 1, NULL, 10), n0 + 21);
  char buf[16] = "";
  f = fopen(victim, "rb");
  assert_non_null(fgets(buf, sizeof buf, f));
  fclose(f);
  assert_string_equal(buf, "keep\n");
  for (unsigned n = n0 + 1; n <= n0 + 20; n++) {
    assert_int_equal(rf__tmp_name(path, n, link, sizeof link), 0);
    unlink(link);
  }
  unlink(path);
  unlink(victim);
  assert_int_equal(fault_dir_entries(rft_dir, NULL, 0), 0);
}


/* The bytes of a good write of w, malloc'ed, and their count. */
static uint8_t *good_bytes(const writer *w, size_t *n) {
  char path[512], err[512] = "";
  path_of(w, path, sizeof path);
  assert_int_equal(w->write(path, err, sizeof err), RF_OK);
  uint8_t *b = rft_read_file(path, n);
  assert_non_null(b);
  unlink(path);
  return b;
}

static mode_t kind_of(const char *p) {
  struct stat st;
  return lstat(p, &st) == 0 ? (st.st_mode & S_IFMT) : 0;
}

/* What is at the path decides how it is written: a character device and a
 * FIFO in place (the node stays), a symlink followed (the link stays, its
 * target replaced, a dangling one's target created), a block device, a
 * directory or a socket refused and left as they are, a replaced file's
 * mode kept. The nodes are made here, never the system's. */
static void test_destination_kinds(void **state) {
  (void)state;
  char dev[512], fifo[512], blk[512], target[512], link[512], dangling[512], err[512];
  snprintf(dev, sizeof dev, "%s/null", rft_dir);
  snprintf(fifo, sizeof fifo, "%s/fifo", rft_dir);
  snprintf(blk, sizeof blk, "%s/blk", rft_dir);
  snprintf(target, sizeof target, "%s/target", rft_dir);
  snprintf(link, sizeof link, "%s/link", rft_dir);
  snprintf(dangling, sizeof dangling, "%s/dangling", rft_dir);
  for (size_t k = 0; k < NWRITERS; k++) {
    const writer *w = &writers[k];
    size_t n_good, n;
    uint8_t *good = good_bytes(w, &n_good);

    assert_int_equal(mknod(dev, S_IFCHR | 0666, makedev(1, 3)), 0);
    assert_int_equal(w->write(dev, err, sizeof err), RF_OK);
    assert_int_equal(kind_of(dev), S_IFCHR);
    assert_int_equal(fault_dir_entries(rft_dir, NULL, 0), 1);
    assert_int_equal(unlink(dev), 0);

    /* A FIFO with a reader gets the bytes; without one, an error at once. */
    assert_int_equal(mkfifo(fifo, 0600), 0);
    int rd = open(fifo, O_RDONLY | O_NONBLOCK);
    assert_true(rd >= 0);
    uint8_t *got = malloc(n_good + 1);
    size_t have = 0;
    pid_t pid = fork();
    assert_true(pid >= 0);
    if (pid == 0) _exit(w->write(fifo, err, sizeof err) == RF_OK ? 0 : 1);
    for (;;) { /* drain while the child writes */
      ssize_t r = read(rd, got + have, n_good + 1 - have);
      if (r > 0) have += (size_t)r;
      int status;
      if (r <= 0 && waitpid(pid, &status, WNOHANG) == pid) {
        assert_true(WIFEXITED(status) && WEXITSTATUS(status) == 0);
        while ((r = read(rd, got + have, n_good + 1 - have)) > 0) have += (size_t)r;
        break;
      }
      if (r <= 0) usleep(1000);
    }
    close(rd);
    assert_int_equal(have, n_good);
    assert_memory_equal(got, good, n_good);
    free(got);
    assert_int_equal(w->write(fifo, err, sizeof err), RF_EWRITE);
    assert_non_null(strstr(err, ": cannot write: no process reads the FIFO"));
    assert_int_equal(kind_of(fifo), S_IFIFO);
    assert_int_equal(fault_dir_entries(rft_dir, NULL, 0), 1);
    assert_int_equal(unlink(fifo), 0);

    assert_int_equal(mknod(blk, S_IFBLK | 0600, makedev(7, 200)), 0);
    assert_int_equal(w->write(blk, err, sizeof err), RF_EWRITE);
    char want[700];
    snprintf(want, sizeof want, "%s: cannot write: is a block device, not written over", blk);
    assert_string_equal(err, want);
    assert_int_equal(kind_of(blk), S_IFBLK);
    assert_int_equal(unlink(blk), 0);

    /* A symlink: the target replaced, with its mode; the link kept. */
    rft_write_file(target, "old", 3);
    assert_int_equal(chmod(target, 0640), 0);
    assert_int_equal(symlink("target", link), 0);
    assert_int_equal(w->write(link, err, sizeof err), RF_OK);
    assert_int_equal(kind_of(link), S_IFLNK);
    uint8_t *b = rft_read_file(target, &n);
    assert_int_equal(n, n_good);
    assert_memory_equal(b, good, n);
    free(b);
    struct stat st;
    assert_int_equal(stat(target, &st), 0);
    assert_int_equal(st.st_mode & 07777, 0640);
    assert_int_equal(symlink("created", dangling), 0);
    assert_int_equal(w->write(dangling, err, sizeof err), RF_OK);
    assert_int_equal(kind_of(dangling), S_IFLNK);
    assert_int_equal(file_size(rft_path("created")), (long)n_good);
    unlink(rft_path("created"));
    unlink(dangling);
    unlink(link);
    unlink(target);
    assert_int_equal(fault_dir_entries(rft_dir, NULL, 0), 0);
    free(good);
  }
}

/* A 250-character name (legal: NAME_MAX is 255) is written, and checked. */
static void test_long_name(void **state) {
  (void)state;
  char name[251], path[800], err[512];
  memset(name, 'n', 250);
  name[250] = '\0';
  memcpy(name + 246, ".png", 4);
  snprintf(path, sizeof path, "%s/%s", rft_dir, name);
  for (size_t k = 0; k < NWRITERS; k++) {
    assert_int_equal(rf_output_check(path, err, sizeof err), RF_OK);
    assert_int_equal(writers[k].write(path, err, sizeof err), RF_OK);
    assert_true(file_size(path) > 0);
    assert_int_equal(fault_dir_entries(rft_dir, NULL, 0), 1);
    unlink(path);
  }
}

/* rf_output_check says before a run what the writer would say after it. */
static void test_output_check(void **state) {
  (void)state;
  char path[600], err[512], werr[512];
  snprintf(path, sizeof path, "%s/no/such/x.png", rft_dir);
  assert_int_equal(rf_output_check(path, err, sizeof err), RF_EWRITE);
  assert_int_equal(write_png(path, werr, sizeof werr), RF_EWRITE);
  assert_string_equal(err, werr);
  snprintf(path, sizeof path, "%s/adir", rft_dir);
  assert_int_equal(mkdir(path, 0755), 0);
  assert_int_equal(rf_output_check(path, err, sizeof err), RF_EWRITE);
  assert_int_equal(write_png(path, werr, sizeof werr), RF_EWRITE);
  assert_string_equal(err, werr);
  rmdir(path);
  snprintf(path, sizeof path, "%s/file/x.png", rft_dir);
  rft_write_file(rft_path("file"), "x", 1);
  assert_int_equal(rf_output_check(path, err, sizeof err), RF_EWRITE);
  assert_non_null(strstr(err, "x.png: cannot create: Not a directory"));
  unlink(rft_path("file"));
  snprintf(path, sizeof path, "%s/fine.png", rft_dir);
  assert_int_equal(rf_output_check(path, err, sizeof err), RF_OK);
  assert_int_equal(fault_dir_entries(rft_dir, NULL, 0), 0);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_write_errors_every_offset),
      cmocka_unit_test(test_commit_failures),
      cmocka_unit_test(test_existing_file_untouched),
      cmocka_unit_test(test_alloc_failures),
      cmocka_unit_test(test_bad_destinations),
      cmocka_unit_test(test_stale_temporary_untouched),
      cmocka_unit_test(test_destination_kinds),
      cmocka_unit_test(test_long_name),
      cmocka_unit_test(test_output_check),
  };
  return cmocka_run_group_tests(tests, fixtures, free_fixtures);
}
