/* What the built tools do with their output paths: a device or FIFO written
 * in place, a block device or directory refused, an output that is the
 * input or another output refused before anything is written, every output
 * directory checked before the render, a failed run that keeps what existed
 * and the frames it completed, long names, kept modes, the memory limit,
 * SIGINT / SIGTERM clean-up and messages that stay one line. Device nodes
 * are made in the scratch directory, never the system's. */
#include <errno.h>
#include <setjmp.h>
#include <signal.h>
#include <stdarg.h>
#include <stddef.h>
#include <sys/sysmacros.h>
#include <time.h>
#include <cmocka.h>

#define RFT_TAG "outputs"
#include "rf_test_util.h"

static rft_outcome r;

static void render(const char *args) { rft_exec(rft_tool("rf-render"), args, rft_dir, &r); }
static void brick(const char *args) { rft_exec(rft_tool("rf-brick"), args, rft_dir, &r); }
static void gen(const char *args) { rft_exec(rft_tool("rf-gen"), args, rft_dir, &r); }

#define VOL "--volume=D/v.raw --dims=16,16,16 --dtype=uint8 --size=24 --cell=8 --workers=2 --quiet "

/* The run failed with exactly this stderr (D/ stands for the directory). */
static void expect_err(int rc, const char *want) {
  char full[4096];
  const char *p = want;
  char *q = full;
  while (*p && q < full + sizeof full - 600) {
    if (p[0] == 'D' && p[1] == '/' && (p == want || p[-1] == ' ' || p[-1] == '=')) {
      q += snprintf(q, 600, "%s/", rft_dir);
      p += 2;
    } else {
      *q++ = *p++;
    }
  }
  *q = '\0';
  if (r.rc != rc || strcmp(r.err, full) != 0)
    fail_msg("rc %d, stderr '%s'; want rc %d, '%s'", r.rc, r.err, rc, full);
}

static mode_t kind(const char *name) {
  struct stat st;
  return lstat(rft_path(name), &st) == 0 ? (st.st_mode & S_IFMT) : 0;
}

static void no_temporaries(void) {
  DIR *d = opendir(rft_dir);
  struct dirent *e;
  while (d && (e = readdir(d)))
    if (strstr(e->d_name, ".tmp.")) fail_msg("temporary left: %s", e->d_name);
  if (d) closedir(d);
}

static void expect_text(const char *name, const char *text) {
  char buf[256];
  rft_slurp(rft_path(name), buf, sizeof buf);
  assert_string_equal(buf, text);
}

static void test_output_is_an_input(void **state) {
  (void)state;
  size_t n0, n;
  uint8_t *before = rft_read_file(rft_path("v.raw"), &n0);
  render(VOL "--output=D/v.raw");
  expect_err(1, "rf-render: --output: D/v.raw: is the input volume; not written over\n");
  render(VOL "--stats=D/v.raw");
  expect_err(1, "rf-render: --stats: D/v.raw: is the input volume; not written over\n");
  render(VOL "--output=D/o.png --stats=D/o.png");
  expect_err(1, "rf-render: --stats: D/o.png: is the same file as --output D/o.png; not written over\n");
  /* Through a symlink, a hard link and another spelling. */
  assert_int_equal(symlink("v.raw", rft_path("alias.png")), 0);
  render(VOL "--output=D/alias.png");
  expect_err(1, "rf-render: --output: D/alias.png: is the input volume; not written over\n");
  assert_int_equal(link(rft_path("v.raw"), rft_path("hard.json")), 0);
  render(VOL "--output=D/o.png --stats=D/hard.json");
  expect_err(1, "rf-render: --stats: D/hard.json: is the input volume; not written over\n");
  render(VOL "--output=D/./o.png --stats=D/o.png");
  expect_err(1, "rf-render: --stats: D/o.png: is the same file as --output D/./o.png; not written over\n");
  /* Any frame of a pattern. */
  assert_int_equal(link(rft_path("v.raw"), rft_path("f-2.png")), 0);
  render(VOL "--frames=4 --output=D/f-%d.png");
  expect_err(1, "rf-render: --output: D/f-2.png: is the input volume; not written over\n");
  assert_int_equal(kind("f-0.png"), 0);
  unlink(rft_path("f-2.png"));
  render(VOL "--frames=4 --output=D/f-%d.png --stats=D/f-3.png");
  expect_err(1, "rf-render: --stats: D/f-3.png: is the same file as --output D/f-3.png; not written over\n");
  uint8_t *after = rft_read_file(rft_path("v.raw"), &n);
  assert_int_equal(n, n0);
  assert_memory_equal(before, after, n);
  free(before);
  free(after);
  /* rf-brick build onto its input. */
  gen("head --size=12 -o D/in.nrrd");
  assert_int_equal(r.rc, 0);
  before = rft_read_file(rft_path("in.nrrd"), &n0);
  brick("build D/in.nrrd -o D/in.nrrd");
  expect_err(1, "rf-brick: D/in.nrrd: is the input D/in.nrrd; not written over\n");
  after = rft_read_file(rft_path("in.nrrd"), &n);
  assert_int_equal(n, n0);
  assert_memory_equal(before, after, n);
  free(before);
  free(after);
  unlink(rft_path("alias.png"));
  unlink(rft_path("hard.json"));
  unlink(rft_path("f-2.png"));
  unlink(rft_path("in.nrrd"));
  no_temporaries();
}

/* A character device made here stays one: every tool writes into it. A
 * block device or a directory is refused with one line. */
static void test_devices(void **state) {
  (void)state;
  assert_int_equal(mknod(rft_path("null"), S_IFCHR | 0666, makedev(1, 3)), 0);
  render(VOL "--output=D/null --stats=D/null");
  expect_err(0, "");
  gen("head --size=8 -o D/null");
  expect_err(0, "");
  gen("head --size=8 -o D/small.nrrd");
  brick("build D/small.nrrd --cell=4 -o D/null");
  expect_err(0, "");
  assert_int_equal(kind("null"), S_IFCHR);
  assert_int_equal(mknod(rft_path("blk"), S_IFBLK | 0600, makedev(7, 200)), 0);
  render(VOL "--output=D/blk");
  expect_err(1, "rf-render: --output: D/blk: cannot write: is a block device, not written over\n");
  render(VOL "--stats=D/blk");
  expect_err(1, "rf-render: --stats: D/blk: cannot write: is a block device, not written over\n");
  gen("head --size=8 -o D/blk");
  expect_err(1, "rf-gen: D/blk: cannot write: is a block device, not written over\n");
  brick("build D/small.nrrd -o D/blk");
  expect_err(1, "rf-brick: D/blk: cannot write: is a block device, not written over\n");
  assert_int_equal(kind("blk"), S_IFBLK);
  assert_int_equal(mkdir(rft_path("adir"), 0755), 0);
  render(VOL "--output=D/adir");
  expect_err(1, "rf-render: --output: D/adir: cannot write: Is a directory\n");
  brick("build D/small.nrrd -o D/adir");
  expect_err(1, "rf-brick: D/adir: cannot write: Is a directory\n");
  assert_int_equal(kind("adir"), S_IFDIR);
  /* A symlink is followed: its target replaced, the link kept. */
  rft_write_file(rft_path("target.png"), "old", 3);
  assert_int_equal(symlink("target.png", rft_path("link.png")), 0);
  render(VOL "--output=D/link.png");
  expect_err(0, "");
  assert_int_equal(kind("link.png"), S_IFLNK);
  size_t n;
  uint8_t *png = rft_read_file(rft_path("target.png"), &n);
  assert_true(n > 8 && memcmp(png, "\x89PNG", 4) == 0);
  free(png);
  unlink(rft_path("null"));
  unlink(rft_path("blk"));
  rmdir(rft_path("adir"));
  unlink(rft_path("small.nrrd"));
  unlink(rft_path("target.png"));
  unlink(rft_path("link.png"));
  no_temporaries();
}

/* A failed run deletes nothing that was there before it, and keeps the
 * frames it completed. */
static void test_failed_run_keeps_files(void **state) {
  (void)state;
  rft_write_file(rft_path("f-000.png"), "OLD\n", 4);
  assert_int_equal(mkdir(rft_path("f-002.png"), 0755), 0);
  render(VOL "--frames=3 --output=D/f-%03d.png");
  expect_err(1, "rf-render: --output: D/f-002.png: cannot write: Is a directory\n");
  expect_text("f-000.png", "OLD\n");
  assert_int_equal(kind("f-001.png"), 0);
  assert_int_equal(kind("f-002.png"), S_IFDIR);
  rmdir(rft_path("f-002.png"));
  /* Frame 2 fails only when written (a FIFO nobody reads): 0 and 1 stay. */
  assert_int_equal(mkfifo(rft_path("f-002.png"), 0600), 0);
  render(VOL "--frames=3 --frames-per-phase=1 --output=D/f-%03d.png --stats=D/s.json");
  expect_err(1, "rf-render: --output: D/f-002.png: cannot write: no process reads the FIFO\n");
  size_t n;
  uint8_t *png = rft_read_file(rft_path("f-000.png"), &n);
  assert_true(n > 8 && memcmp(png, "\x89PNG", 4) == 0);
  free(png);
  assert_int_equal(kind("f-001.png"), S_IFREG);
  assert_int_equal(kind("f-002.png"), S_IFIFO);
  assert_int_equal(kind("s.json"), 0);
  no_temporaries();
  unlink(rft_path("f-000.png"));
  unlink(rft_path("f-001.png"));
  unlink(rft_path("f-002.png"));
  /* The frames are written by a thread of their own while the workers go
   * on: one that fails stops it, so no later frame is written, and the
   * render stops at its next phase. */
  assert_int_equal(mkfifo(rft_path("f-001.png"), 0600), 0);
  render(VOL "--frames=6 --frames-per-phase=1 --output=D/f-%03d.png");
  expect_err(1, "rf-render: --output: D/f-001.png: cannot write: no process reads the FIFO\n");
  assert_int_equal(kind("f-000.png"), S_IFREG);
  assert_int_equal(kind("f-001.png"), S_IFIFO);
  for (int f = 2; f < 6; f++) {
    char name[32];
    snprintf(name, sizeof name, "f-%03d.png", f);
    assert_int_equal(kind(name), 0);
  }
  no_temporaries();
  unlink(rft_path("f-000.png"));
  unlink(rft_path("f-001.png"));
}

/* Wave images this run created go when it fails; one that was there stays. */
static void test_failed_run_removes_its_waves(void **state) {
  (void)state;
  rft_write_file(rft_path("w-0001.png"), "OLD\n", 4);
  assert_int_equal(mkfifo(rft_path("o.png"), 0600), 0);
  render(VOL "--wave=D/w-%04d.png --output=D/o.png");
  expect_err(1, "rf-render: --output: D/o.png: cannot write: no process reads the FIFO\n");
  assert_int_equal(kind("w-0000.png"), 0);
  assert_int_equal(kind("w-0002.png"), 0);
  assert_int_equal(kind("w-0001.png"), S_IFREG);
  assert_int_equal(rft_count_files(rft_dir), 3); /* v.raw, o.png, w-0001.png */
  unlink(rft_path("o.png"));
  render(VOL "--wave=D/w-%04d.png --output=D/o.png");
  expect_err(0, "");
  assert_int_equal(kind("w-0000.png"), S_IFREG);
  assert_int_equal(kind("w-0003.png"), S_IFREG);
  for (int i = 0; i < 4; i++) {
    char name[32];
    snprintf(name, sizeof name, "w-%04d.png", i);
    unlink(rft_path(name));
  }
  unlink(rft_path("o.png"));
}

/* Every output directory is checked before the volume is even read. */
static void test_directories_checked_first(void **state) {
  (void)state;
  render("--volume=D/absent.raw --dims=16,16,16 --dtype=uint8 --quiet --frames=200 "
         "--output=D/no/such/f-%03d.png");
  expect_err(1, "rf-render: --output: D/no/such/f-000.png: cannot create: No such file or directory\n");
  assert_int_equal(mkdir(rft_path("d0"), 0755), 0);
  render(VOL "--frames=2 --output=D/d%d/f.png --stats=D/s.json");
  expect_err(1, "rf-render: --output: D/d1/f.png: cannot create: No such file or directory\n");
  assert_int_equal(rft_count_files(rft_path("d0")), 0);
  render(VOL "--stats=D/no/s.json --output=D/o.png");
  expect_err(1, "rf-render: --stats: D/no/s.json: cannot create: No such file or directory\n");
  render(VOL "--wave=D/no/w%d.png --output=D/o.png");
  expect_err(1, "rf-render: --wave: D/no/w0.png: cannot create: No such file or directory\n");
  rft_write_file(rft_path("file"), "x", 1);
  brick("build D/v.raw --dims=16,16,16 --dtype=uint8 -o D/file/x.rfb");
  expect_err(1, "rf-brick: D/file/x.rfb: cannot create: Not a directory\n");
  gen("head --size=8 -o D/no/such/x.nrrd");
  expect_err(1, "rf-gen: D/no/such/x.nrrd: cannot create: No such file or directory\n");
  assert_int_equal(kind("o.png"), 0);
  assert_int_equal(kind("s.json"), 0);
  unlink(rft_path("file"));
  rmdir(rft_path("d0"));
}

/* A 250-character name works for every tool; a replaced file keeps its mode. */
static void test_long_names_and_modes(void **state) {
  (void)state;
  char name[251], args[1200];
  memset(name, 'x', 250);
  name[250] = '\0';
  memcpy(name + 246, ".png", 4);
  snprintf(args, sizeof args, VOL "--output=D/%s", name);
  render(args);
  expect_err(0, "");
  assert_int_equal(kind(name), S_IFREG);
  unlink(rft_path(name));
  memcpy(name + 246, ".rfb", 4);
  snprintf(args, sizeof args, "build D/v.raw --dims=16,16,16 --dtype=uint8 -o D/%s", name);
  brick(args);
  expect_err(0, "");
  assert_int_equal(kind(name), S_IFREG);
  unlink(rft_path(name));
  memcpy(name + 245, ".nrrd", 5);
  snprintf(args, sizeof args, "head --size=8 -o D/%s", name);
  gen(args);
  expect_err(0, "");
  unlink(rft_path(name));
  /* Modes. */
  struct stat st;
  rft_write_file(rft_path("o.png"), "old", 3);
  chmod(rft_path("o.png"), 0604);
  rft_write_file(rft_path("s.json"), "old", 3);
  chmod(rft_path("s.json"), 0600);
  render(VOL "--output=D/o.png --stats=D/s.json");
  expect_err(0, "");
  assert_int_equal(stat(rft_path("o.png"), &st), 0);
  assert_int_equal(st.st_mode & 07777, 0604);
  assert_int_equal(stat(rft_path("s.json"), &st), 0);
  assert_int_equal(st.st_mode & 07777, 0600);
  rft_write_file(rft_path("x.rfb"), "old", 3);
  chmod(rft_path("x.rfb"), 0640);
  brick("build D/v.raw --dims=16,16,16 --dtype=uint8 -o D/x.rfb");
  expect_err(0, "");
  assert_int_equal(stat(rft_path("x.rfb"), &st), 0);
  assert_int_equal(st.st_mode & 07777, 0640);
  unlink(rft_path("o.png"));
  unlink(rft_path("s.json"));
  unlink(rft_path("x.rfb"));
  no_temporaries();
}

/* --memory: refused before the render when even one frame per phase does
 * not fit; lowers the automatic frames per phase when fewer fit. */
static void test_memory(void **state) {
  (void)state;
  render(VOL "--memory=1M --size=512 --output=D/o.png");
  if (r.rc != 1 || strncmp(r.err, "rf-render: --memory: the render needs ", 38) != 0 ||
      !strstr(r.err, " (2 workers x (8 cache slots of 6.8 KiB + rays ") ||
      !strstr(r.err, ") + 1 frame of 4.0 MiB), more than 1.0 MiB allowed; lower --cache, "
                     "--workers or --size, or raise --memory\n") ||
      strchr(r.err, '\n') != r.err + strlen(r.err) - 1)
    fail_msg("rc %d: %s", r.rc, r.err);
  assert_int_equal(kind("o.png"), 0);
  /* Eight frames, one phase by default; a limit that holds two per phase.
   * Zoomed in, every pixel's ray meets the volume, so each frame holds 32
   * rows x 64 rays a worker. */
  render(VOL "--size=64 --frames=8 --rotate=0.5 --zoom=4 --output=D/a-%d.png --stats=D/a.json");
  expect_err(0, "");
  char buf[4096];
  rft_slurp(rft_path("a.json"), buf, sizeof buf);
  assert_non_null(strstr(buf, "\"phases\": 1,"));
  uint64_t per_ray = rf_render_ray_bytes();
  /* 2 workers x (8 slots of 12^3 floats + k x 32 rows x 64 rays) + 2k frames */
  uint64_t need2 = 2 * (8 * 1728 * 4 + 2 * 32 * 64 * per_ray) + 4 * 64 * 64 * 16;
  char args[512];
  snprintf(args, sizeof args,
           VOL "--size=64 --frames=8 --rotate=0.5 --zoom=4 --output=D/b-%%d.png --stats=D/b.json "
               "--memory=%llu",
           (unsigned long long)(need2 + 1000));
  render(args);
  expect_err(0, "");
  rft_slurp(rft_path("b.json"), buf, sizeof buf);
  assert_non_null(strstr(buf, "\"phases\": 4,"));
  for (int f = 0; f < 8; f++) {
    char a[32], b[32];
    size_t na, nb;
    snprintf(a, sizeof a, "a-%d.png", f);
    snprintf(b, sizeof b, "b-%d.png", f);
    uint8_t *x = rft_read_file(rft_path(a), &na), *y = rft_read_file(rft_path(b), &nb);
    assert_int_equal(na, nb);
    assert_memory_equal(x, y, na);
    free(x);
    free(y);
    unlink(rft_path(a));
    unlink(rft_path(b));
  }
  unlink(rft_path("a.json"));
  unlink(rft_path("b.json"));
  /* At zoom 1 only the rays that meet the volume are counted: the same limit
   * holds k frames a phase for the k that the counted rays give. */
  rf_render_settings s;
  rf_render_settings_default(&s);
  s.width = s.height = 64, s.frames = 8, s.rotate = 0.5, s.workers = 2, s.step = 0.5;
  rf_volume_info vi = {{16, 16, 16}, {1, 1, 1}, RF_DTYPE_UINT8};
  rf_grid g;
  assert_int_equal(rf_grid_init(&g, &vi, 8), RF_OK);
  int64_t hits = rf_render_most_frame_rays(&s, &g);
  assert_true(hits > 0 && hits < 32 * 64);
  int k = 1;
  while (k < 8 && 2 * (8 * 1728 * 4 + (uint64_t)(k + 1) * (uint64_t)hits * per_ray) +
                          (uint64_t)(2 * (k + 1) < 8 ? 2 * (k + 1) : 8) * 64 * 64 * 16 <=
                      need2 + 1000)
    k++;
  assert_true(k > 2); /* more than the every-pixel count allowed */
  snprintf(args, sizeof args,
           VOL "--size=64 --frames=8 --rotate=0.5 --output=D/c-%%d.png --stats=D/c.json --memory=%llu",
           (unsigned long long)(need2 + 1000));
  render(args);
  expect_err(0, "");
  rft_slurp(rft_path("c.json"), buf, sizeof buf);
  char want[32];
  snprintf(want, sizeof want, "\"phases\": %d,", (8 + k - 1) / k);
  if (!strstr(buf, want)) fail_msg("k = %d: want %s in %s", k, want, buf);
  for (int f = 0; f < 8; f++) {
    char c[32];
    snprintf(c, sizeof c, "c-%d.png", f);
    unlink(rft_path(c));
  }
  unlink(rft_path("c.json"));
  /* With shadows the light grid (16^3 nodes at --shadow-res=1, 4 bytes
   * each, one per process) and each worker's light slots (the 8 cells of
   * 12^3 floats) count too, to the byte: one frame of 64^2 at zoom 4. */
  const uint64_t need1 = 2 * (8 * 1728 * 4 + 32 * 64 * per_ray) + 64 * 64 * 16;
  const uint64_t light = 16 * 16 * 16 * 4 + 2 * (8 * 1728 * 4);
  const char *const sh[] = {"", "--shadows --shadow-res=1 ", "--shadows --shadow-res=1 "};
  const uint64_t lim[] = {need1, need1 + light - 1, need1 + light};
  for (int i = 0; i < 3; i++) {
    snprintf(args, sizeof args, VOL "--size=64 --zoom=4 %s--output=D/l.png --memory=%llu", sh[i],
             (unsigned long long)lim[i]);
    render(args);
    if (i == 1) {
      if (r.rc != 1 || !strstr(r.err, " + the light grid of 16.0 KiB and 54.0 KiB of light slots "
                                      "a worker), more than ") ||
          !strstr(r.err, "--size, raise --shadow-res or --shadow-level, or raise --memory\n"))
        fail_msg("rc %d: %s", r.rc, r.err);
      assert_int_equal(kind("l.png"), 0);
    } else {
      expect_err(0, "");
      unlink(rft_path("l.png"));
    }
  }
}

/* Start a tool, wait until a file whose name holds `mark` appears in the
 * directory, send sig, and return how it ended. */
static int kill_when(const char *exe, char *const argv[], const char *mark, int sig) {
  pid_t pid = fork();
  assert_true(pid >= 0);
  if (pid == 0) {
    int null = open("/dev/null", O_WRONLY);
    dup2(null, 1), dup2(null, 2);
    signal(SIGINT, SIG_DFL); /* as from a terminal, even if we were started in the background */
    signal(SIGTERM, SIG_DFL);
    execv(exe, argv);
    _exit(127);
  }
  int seen = 0, status;
  for (int i = 0; i < 20000 && !seen; i++) {
    DIR *d = opendir(rft_dir);
    struct dirent *e;
    while (d && (e = readdir(d)))
      if (strstr(e->d_name, mark)) seen = 1;
    if (d) closedir(d);
    if (!seen) usleep(500);
    if (waitpid(pid, &status, WNOHANG) == pid) fail_msg("%s ended before '%s' appeared", exe, mark);
  }
  assert_true(seen);
  kill(pid, sig);
  assert_int_equal(waitpid(pid, &status, 0), pid);
  return status;
}

static void test_signals(void **state) {
  (void)state;
  gen("head --size=160 -o D/big.nrrd");
  assert_int_equal(r.rc, 0);
  char exe[1024], in[600], out[600];
  snprintf(exe, sizeof exe, "%s", rft_tool("rf-brick"));
  snprintf(in, sizeof in, "%s", rft_path("big.nrrd"));
  snprintf(out, sizeof out, "%s", rft_path("big.rfb"));
  char *bargv[] = {exe, "build", in, "--cell=8", "--zstd-level=19", "--threads=1", "-o", out, NULL};
  int st = kill_when(exe, bargv, ".tmp.", SIGINT);
  assert_true(WIFSIGNALED(st) && WTERMSIG(st) == SIGINT);
  no_temporaries();
  assert_int_equal(kind("big.rfb"), 0);
  /* rf-render: its wave images and temporaries go. */
  char vol[700], wave[700], o[700];
  snprintf(exe, sizeof exe, "%s", rft_tool("rf-render"));
  snprintf(vol, sizeof vol, "--volume=%s", rft_path("big.nrrd"));
  snprintf(wave, sizeof wave, "--wave=%s", rft_path("w%05d.png"));
  snprintf(o, sizeof o, "--output=%s", rft_path("o.png"));
  char *rargv[] = {exe, vol, wave, o, "--size=256", "--cell=4", "--workers=2", "--quiet", NULL};
  st = kill_when(exe, rargv, "w00002.png", SIGTERM);
  assert_true(WIFSIGNALED(st) && WTERMSIG(st) == SIGTERM);
  no_temporaries();
  assert_int_equal(rft_count_files(rft_dir), 2); /* v.raw, big.nrrd */
  unlink(rft_path("big.nrrd"));
}

/* Messages: a control character in a name is escaped; a rank variable alone
 * does not silence errors; the step's limit names the option. */
static void test_messages(void **state) {
  (void)state;
  char name[64];
  snprintf(name, sizeof name, "%s", "a\nrf-render:b.raw");
  char args[256];
  snprintf(args, sizeof args, "--volume=D/%s --dims=16,16,16 --dtype=uint8 --quiet", name);
  render(args);
  expect_err(1, "rf-render: D/a\\nrf-render:b.raw: no such file\n");
  brick("info D/a\tb.rfb");
  expect_err(1, "rf-brick: D/a\\tb.rfb: cannot open: No such file or directory\n");
  setenv("OMPI_COMM_WORLD_RANK", "1", 1);
  render("--volme=x");
  unsetenv("OMPI_COMM_WORLD_RANK");
  expect_err(2, "rf-render: unknown option '--volme' (see rf-render --help)\n");
  setenv("OMPI_COMM_WORLD_RANK", "1", 1);
  setenv("OMPI_COMM_WORLD_SIZE", "1", 1);
  render("--volme=x --provider=mpi");
  unsetenv("OMPI_COMM_WORLD_RANK");
  unsetenv("OMPI_COMM_WORLD_SIZE");
  expect_err(2, "rf-render: unknown option '--volme' (see rf-render --help)\n");
  render(VOL "--step=1e-9 --output=D/o.png");
  expect_err(1, "rf-render: --step: 1e-09 is too small for this volume: a ray would take more than "
                "2e9 samples (want --step >= 6.93e-08)\n");
  assert_int_equal(kind("o.png"), 0);
}

static int setup(void **state) {
  if (rft_setup(state)) return -1;
  uint8_t v[16 * 16 * 16];
  for (int i = 0; i < (int)sizeof v; i++) v[i] = (uint8_t)((i * 37) % 251);
  return rft_write_file(rft_path("v.raw"), v, sizeof v);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_output_is_an_input),
      cmocka_unit_test(test_devices),
      cmocka_unit_test(test_failed_run_keeps_files),
      cmocka_unit_test(test_failed_run_removes_its_waves),
      cmocka_unit_test(test_directories_checked_first),
      cmocka_unit_test(test_long_names_and_modes),
      cmocka_unit_test(test_memory),
      cmocka_unit_test(test_signals),
      cmocka_unit_test(test_messages),
  };
  return cmocka_run_group_tests(tests, setup, rft_teardown);
}
