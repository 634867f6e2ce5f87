/* Helpers shared by the tests: small deterministic volumes, a shm render in
 * one call, image comparison; scratch directories and whole files; stores
 * written from volumes. With <cmocka.h> included first: group fixtures for
 * the scratch directory, asserting file writes and volume reads, and a
 * runner for the built tools. With "mpi/rf_mpi.h" included first: the
 * counted CHECK of the MPI tests (a failed check must not leave the other
 * ranks stuck in a collective) and rf_mpi settings for a raw volume. */
#ifndef RF_TEST_UTIL_H
#define RF_TEST_UTIL_H

#include <dirent.h>
#include <fcntl.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include "rayfront/rayfront.h"
#include "rayfront/store.h"
#include "disk/rf_disk.h"
#include "shm/rf_shm.h"

/* A volume with structure at every scale: a few soft blobs, a shell, and
 * hashed noise, so images exercise interpolation, skipping (the corners are
 * empty under a ramp starting above 0) and early termination. */
static inline rf_volume *rft_volume(int nx, int ny, int nz, rf_dtype dt, double sp) {
  rf_volume_info in = {{nx, ny, nz}, {sp, sp * 1.25, sp}, dt};
  rf_volume *v = NULL;
  if (rf_volume_create(&v, &in) != RF_OK) return NULL;
  void *d = rf_volume_data(v);
  for (int k = 0; k < nz; k++)
    for (int j = 0; j < ny; j++)
      for (int i = 0; i < nx; i++) {
        double x = (i + 0.5) / nx - 0.5, y = (j + 0.5) / ny - 0.5, z = (k + 0.5) / nz - 0.5;
        double r = sqrt(x * x + y * y + z * z);
        double val = 0;
        if (r < 0.42) val += 120.0 * (1.0 - r / 0.42);
        if (fabs(r - 0.3) < 0.04) val += 90.0;
        double bx = x - 0.15, by = y + 0.1, bz = z - 0.05;
        val += 110.0 * exp(-(bx * bx + by * by + bz * bz) / 0.004);
        uint32_t h = (uint32_t)(i * 73856093u) ^ (uint32_t)(j * 19349663u) ^ (uint32_t)(k * 83492791u);
        h = (h ^ (h >> 13)) * 0x5bd1e995u;
        if (r < 0.45) val += (double)(h >> 28);
        size_t o = (size_t)i + (size_t)nx * ((size_t)j + (size_t)ny * (size_t)k);
        switch (dt) {
        case RF_DTYPE_UINT8: ((uint8_t *)d)[o] = (uint8_t)(val > 255 ? 255 : val); break;
        case RF_DTYPE_UINT16: ((uint16_t *)d)[o] = (uint16_t)(val * 200); break;
        case RF_DTYPE_INT16: ((int16_t *)d)[o] = (int16_t)(val * 100 - 3000); break;
        case RF_DTYPE_FLOAT32: ((float *)d)[o] = (float)(val / 255.0); break;
        }
      }
  return v;
}

/* Render the brick store at path with the disk provider, one per worker (at
 * most 3); per_worker may be NULL. Returns the status. */
static inline rf_status rft_render_disk(const char *path, const rf_render_settings *s,
                                        rf_image **img, rf_worker_stats *per_worker) {
  rf_store *d = NULL;
  rf_provider *pv[3] = {0};
  rf_worker_stats pw[3];
  rf_status st = s->workers >= 1 && s->workers <= 3 ? rf_store_open(&d, path, NULL, NULL, 0)
                                                    : RF_EINVAL;
  for (int w = 0; st == RF_OK && w < s->workers; w++) {
    rf_disk_config c;
    rf_disk_config_default(&c);
    c.store = d;
    st = rf_provider_open(&pv[w], &rf_disk_methods, &c);
  }
  if (st == RF_OK) st = rf_image_create(img, s->width, s->height, s->frames);
  if (st == RF_OK) st = rf_render_threads(s, pv, *img, per_worker ? per_worker : pw);
  for (int w = 0; w < 3; w++) rf_provider_close(&pv[w]);
  rf_store_close(&d);
  return st;
}

typedef struct rft_run {
  int cell, workers;
  uint64_t seed;
} rft_run;

/* Render with the shm provider; per_worker may be NULL. Returns the status. */
static inline rf_status rft_render_shm(const rf_volume *vol, const rf_render_settings *s,
                                       int cell, rf_image **img, rf_worker_stats *per_worker,
                                       rf_worker_stats *total) {
  rf_shm *shm = NULL;
  rf_status st = rf_shm_create(&shm, vol, cell, s->workers, s->seed);
  if (st != RF_OK) return st;
  rf_provider **pv = calloc((size_t)s->workers, sizeof *pv);
  rf_worker_stats *pw = calloc((size_t)s->workers, sizeof *pw);
  for (int w = 0; st == RF_OK && w < s->workers; w++) {
    rf_shm_config cfg = {shm, w};
    st = rf_provider_open(&pv[w], &rf_shm_methods, &cfg);
  }
  if (st == RF_OK) st = rf_image_create(img, s->width, s->height, s->frames);
  if (st == RF_OK) st = rf_render_threads(s, pv, *img, pw);
  if (total) {
    memset(total, 0, sizeof *total);
    for (int w = 0; w < s->workers; w++) rf_worker_stats_add(total, &pw[w]);
  }
  if (per_worker) memcpy(per_worker, pw, (size_t)s->workers * sizeof *pw);
  for (int w = 0; w < s->workers; w++) rf_provider_close(&pv[w]);
  free(pv);
  free(pw);
  rf_shm_close(&shm);
  return st;
}

static inline int rft_same_image(const rf_image *a, const rf_image *b) {
  size_t n = (size_t)rf_image_width(a) * (size_t)rf_image_height(a) * 4;
  if (rf_image_width(a) != rf_image_width(b) || rf_image_height(a) != rf_image_height(b) ||
      rf_image_frames(a) != rf_image_frames(b))
    return 0;
  for (int f = 0; f < rf_image_frames(a); f++)
    if (memcmp(rf_image_cframe(a, f), rf_image_cframe(b, f), n * sizeof(float)) != 0) return 0;
  return 1;
}

/* Sum of alpha over all frames: a test that images are not blank. */
static inline double rft_coverage(const rf_image *a) {
  double s = 0;
  size_t n = (size_t)rf_image_width(a) * (size_t)rf_image_height(a);
  for (int f = 0; f < rf_image_frames(a); f++)
    for (size_t i = 0; i < n; i++) s += rf_image_cframe(a, f)[4 * i + 3];
  return s;
}

/* A table row for inputs that must be refused: the text, the status it
 * gets, a word its message contains. */
typedef struct rft_bad_text {
  const char *text;
  rf_status want;
  const char *word;
} rft_bad_text;

/* ---- files and scratch directories ------------------------------------ */

/* A fresh directory under TMPDIR (or /tmp), malloc'ed; NULL on failure. */
static inline char *rft_tmpdir(const char *tag) {
  const char *base = getenv("TMPDIR");
  char *p = malloc(512);
  if (!p) return NULL;
  snprintf(p, 512, "%s/rf-%s-XXXXXX", base && *base ? base : "/tmp", tag);
  if (mkdtemp(p)) return p;
  free(p);
  return NULL;
}

/* Remove path and, if it is a directory, everything below it. */
static inline int rft_remove_all(const char *path) {
  struct stat st;
  if (lstat(path, &st) != 0) return -1;
  if (S_ISDIR(st.st_mode)) {
    DIR *d = opendir(path);
    struct dirent *e;
    char sub[1024];
    while (d && (e = readdir(d))) {
      if (!strcmp(e->d_name, ".") || !strcmp(e->d_name, "..")) continue;
      if ((size_t)snprintf(sub, sizeof sub, "%s/%.*s", path, 255, e->d_name) < sizeof sub)
        rft_remove_all(sub);
    }
    if (d) closedir(d);
  }
  return remove(path);
}

/* Remove a directory from rft_tmpdir with its contents, and free the name. */
static inline void rft_rmtree(char *dir) {
  if (dir) rft_remove_all(dir);
  free(dir);
}

/* Entries in dir, "." and ".." excluded. */
static inline int rft_count_files(const char *dir) {
  DIR *d = opendir(dir);
  struct dirent *e;
  int n = 0;
  while (d && (e = readdir(d)))
    if (strcmp(e->d_name, ".") && strcmp(e->d_name, "..")) n++;
  if (d) closedir(d);
  return n;
}

/* The whole file, malloc'ed (NULL if it cannot be read); its size in *n. */
static inline uint8_t *rft_read_file(const char *path, size_t *n) {
  FILE *f = fopen(path, "rb");
  uint8_t *b = NULL;
  long len;
  *n = 0;
  if (!f) return NULL;
  fseek(f, 0, SEEK_END);
  len = ftell(f);
  fseek(f, 0, SEEK_SET);
  b = malloc(len > 0 ? (size_t)len : 1);
  if (b && fread(b, 1, (size_t)len, f) != (size_t)len) {
    free(b);
    b = NULL;
  }
  fclose(f);
  *n = (size_t)len;
  return b;
}

static inline int rft_write_file(const char *path, const void *b, size_t n) {
  FILE *f = fopen(path, "wb");
  if (!f) return -1;
  int ok = fwrite(b, 1, n, f) == n;
  return fclose(f) == 0 && ok ? 0 : -1;
}

/* At most n - 1 bytes of the file into buf, NUL-terminated ("" if absent). */
static inline void rft_slurp(const char *path, char *buf, size_t n) {
  FILE *f = fopen(path, "rb");
  size_t got = f ? fread(buf, 1, n - 1, f) : 0;
  buf[got] = '\0';
  if (f) fclose(f);
}

/* Write vol to path as a store with cell edge cell, level 3 and threads threads. */
static inline rf_status rft_store(const char *path, const rf_volume *vol, int cell, int threads) {
  rf_store_writer_settings s;
  char err[512];
  rf_store_writer_settings_default(&s);
  s.cell = cell;
  s.threads = threads;
  rf_status st = rf_store_write_volume(path, vol, &s, err, sizeof err);
  if (st != RF_OK) fprintf(stderr, "rft_store: %s\n", err);
  return st;
}

/* The test program's scratch directory (rft_scratch_open, or the group
 * fixtures below); NULL when there is none. */
static inline char **rft_dir_slot(void) {
  static char *dir;
  return &dir;
}
#define rft_dir (*rft_dir_slot())

static inline int rft_scratch_open(const char *tag) {
  rft_dir = rft_tmpdir(tag);
  return rft_dir ? 0 : -1;
}

static inline void rft_scratch_close(void) {
  rft_rmtree(rft_dir);
  rft_dir = NULL;
}

/* A path in the scratch directory (4 rotating buffers). */
static inline const char *rft_path(const char *name) {
  static char buf[4][1024];
  static int which;
  which = (which + 1) % 4;
  snprintf(buf[which], sizeof buf[which], "%s/%s", rft_dir, name);
  return buf[which];
}

/* A lasting renderer with two workers: on resident (shm) if it is not NULL,
 * else on the store at path (disk); NULL if it cannot be opened. */
static inline rf_renderer *rft_renderer(const rf_volume *resident, const char *path, int cell) {
  rf_renderer_settings rs;
  rf_renderer *r = NULL;
  rf_renderer_settings_default(&rs);
  if (resident) rs.resident = resident;
  else rs.provider = "disk", rs.volume = path;
  rs.cell = cell, rs.workers = 2;
  return rf_renderer_open(&r, &rs, NULL, 0) == RF_OK ? r : NULL;
}

/* ---- with CMocka ------------------------------------------------------ */
#ifdef CMOCKA_H_

#ifndef RFT_TAG
#define RFT_TAG "test" /* the scratch directory is TMPDIR/rf-RFT_TAG-XXXXXX */
#endif

/* Group fixtures: a fresh scratch directory, removed with its contents. */
static inline int rft_setup(void **state) {
  (void)state;
  return rft_scratch_open(RFT_TAG);
}

static inline int rft_teardown(void **state) {
  (void)state;
  rft_scratch_close();
  return 0;
}

/* Group fixtures around a test volume and transfer function:
 * rft_volume(nx, ny, nz, dt, 1) and the tf spec over the data's range
 * (by_data) or [0, 255], prepared for step 0.5; then rft_setup. */
static inline int rft_setup_vol_tf(void **state, rf_volume **vol, rf_tf **tf, int nx, int ny,
                                   int nz, rf_dtype dt, const char *spec, int by_data) {
  *vol = rft_volume(nx, ny, nz, dt, 1.0);
  if (!*vol || rf_tf_parse(spec, tf, NULL, 0) != RF_OK) return -1;
  double lo = 0, hi = 255;
  if (by_data) rf_volume_minmax(*vol, &lo, &hi);
  rf_tf_set_range(*tf, lo, hi);
  rf_tf_prepare(*tf, 0.5);
  return rft_setup(state);
}

static inline int rft_teardown_vol_tf(void **state, rf_volume **vol, rf_tf **tf) {
  rf_volume_close(vol);
  rf_tf_close(tf);
  return rft_teardown(state);
}

/* Teardown that fails the group unless the tests left the directory empty. */
static inline int rft_teardown_empty(void **state) {
  (void)state;
  int rc = rmdir(rft_dir);
  if (rc == 0) {
    free(rft_dir);
    rft_dir = NULL;
  }
  return rc;
}

/* Write a then b (either may be empty) to a new file at path. */
static inline void rft_write(const char *path, const void *a, size_t na, const void *b, size_t nb) {
  FILE *f = fopen(path, "wb");
  assert_non_null(f);
  if (na) assert_int_equal(fwrite(a, 1, na, f), na);
  if (nb) assert_int_equal(fwrite(b, 1, nb, f), nb);
  assert_int_equal(fclose(f), 0);
}

/* Write text to name in the scratch directory; returns its path (rft_path's). */
static inline const char *rft_write_text(const char *name, const char *text) {
  const char *path = rft_path(name);
  FILE *f = fopen(path, "w");
  assert_non_null(f);
  fputs(text, f);
  fclose(f);
  return path;
}

#ifdef RF_SLABS_CHECK_H
/* A read that must succeed; the slab reader must agree (slabs_check.h). */
static inline rf_volume *rft_read_ok(const char *path, const rf_read_hints *h) {
  rf_volume *v = NULL;
  char err[512] = "";
  rf_status s = rf_volume_read(path, h, &v, err, sizeof err);
  if (s != RF_OK) print_error("read %s: %s (%s)\n", path, rf_status_name(s), err);
  assert_int_equal(s, RF_OK);
  assert_non_null(v);
  sc_check(path, h, v, RF_OK);
  return v;
}

/* A read that must fail with status want and one error line naming the file
 * and containing word. */
static inline void rft_read_fails(const char *path, const rf_read_hints *h, rf_status want,
                                  const char *word) {
  rf_volume *v = (rf_volume *)(uintptr_t)1;
  char err[512] = "";
  rf_status s = rf_volume_read(path, h, &v, err, sizeof err);
  const char *base = strrchr(path, '/') + 1;
  if (s != want || !strstr(err, word) || !strstr(err, base))
    print_error("%s: got %s '%s', want %s containing '%s'\n", path, rf_status_name(s), err,
                rf_status_name(want), word);
  assert_int_equal(s, want);
  assert_null(v);
  assert_non_null(strstr(err, word));
  assert_non_null(strstr(err, base));
  assert_null(strchr(err, '\n'));
  sc_check(path, h, NULL, want);
}

/* A read that succeeds or fails cleanly: a negative status, no volume, a
 * non-empty message (a single line if one_line). */
static inline rf_status rft_read_any(const char *path, int one_line) {
  rf_volume *v = NULL;
  char err[256] = "";
  rf_status s = rf_volume_read(path, NULL, &v, err, sizeof err);
  sc_check(path, NULL, v, s);
  if (s == RF_OK) {
    assert_non_null(v);
    rf_volume_close(&v);
  } else {
    assert_true(s < 0);
    assert_null(v);
    assert_true(err[0] != '\0');
    if (one_line) assert_null(strchr(err, '\n'));
  }
  return s;
}
#endif

/* A built tool's exit code and what it wrote. */
typedef struct rft_outcome {
  int rc;
  char out[8192], err[8192];
} rft_outcome;

/* The path of a built tool (RF_TOOLS_DIR, or "." without it). */
static inline const char *rft_tool(const char *name) {
  static char buf[2][1024];
  static int which;
  const char *tools = getenv("RF_TOOLS_DIR");
  which ^= 1;
  snprintf(buf[which], sizeof buf[which], "%s/%s", tools ? tools : ".", name);
  return buf[which];
}

/* Run exe with the space-separated args, no shell; a word starting "D/" (at
 * the start, after a space or after '=') has the D replaced by dir. Its
 * stdout and stderr are captured outside dir. */
static inline void rft_exec(const char *exe, const char *args, const char *dir, rft_outcome *r) {
  char line[4096], *argv[64], outp[600], errp[600];
  const char *base = getenv("TMPDIR") && *getenv("TMPDIR") ? getenv("TMPDIR") : "/tmp";
  int argc = 0;
  argv[argc++] = (char *)exe;
  char *p = line;
  for (const char *s = args; *s && p < line + sizeof line - 600; s++) {
    if (s[0] == 'D' && s[1] == '/' && (s == args || s[-1] == ' ' || s[-1] == '='))
      p += snprintf(p, 600, "%s", dir);
    else
      *p++ = *s;
  }
  *p = 0;
  for (char *t = strtok(line, " "); t && argc < 63; t = strtok(NULL, " ")) argv[argc++] = t;
  argv[argc] = NULL;
  snprintf(outp, sizeof outp, "%s/rf-run-out.%ld", base, (long)getpid());
  snprintf(errp, sizeof errp, "%s/rf-run-err.%ld", base, (long)getpid());
  pid_t pid = fork();
  assert_true(pid >= 0);
  if (pid == 0) {
    int o = open(outp, O_WRONLY | O_CREAT | O_TRUNC, 0600);
    int e = open(errp, O_WRONLY | O_CREAT | O_TRUNC, 0600);
    if (o < 0 || e < 0 || dup2(o, 1) < 0 || dup2(e, 2) < 0) _exit(127);
    execv(exe, argv);
    _exit(127);
  }
  int status;
  assert_int_equal(waitpid(pid, &status, 0), pid);
  assert_true(WIFEXITED(status));
  r->rc = WEXITSTATUS(status);
  rft_slurp(outp, r->out, sizeof r->out);
  rft_slurp(errp, r->err, sizeof r->err);
  unlink(outp);
  unlink(errp);
}

/* Run the shell command cmd; returns its exit code (-1 if it did not exit). */
static inline int rft_shell(const char *cmd) {
  int st = system(cmd);
  return WIFEXITED(st) ? WEXITSTATUS(st) : -1;
}

#endif /* CMOCKA_H_ */

/* ---- with MPI --------------------------------------------------------- */
#ifdef RAYFRONT_MPI_H

/* Failed checks so far, this rank and the number of ranks (set by main). */
static int g_fail __attribute__((unused)), g_rank __attribute__((unused)),
    g_size __attribute__((unused));

#define CHECK(cond)                                                             \
  do {                                                                          \
    if (!(cond)) {                                                              \
      g_fail++;                                                                 \
      fprintf(stderr, "rank %d: %s:%d: check failed: %s\n", g_rank, __FILE__, \
              __LINE__, #cond);                                                 \
    }                                                                           \
  } while (0)

/* MPI_Init, and this rank and the number of ranks into g_rank and g_size. */
static inline void rft_mpi_init(int *argc, char ***argv) {
  MPI_Init(argc, argv);
  MPI_Comm_rank(MPI_COMM_WORLD, &g_rank);
  MPI_Comm_size(MPI_COMM_WORLD, &g_size);
}

/* The failed checks of all ranks (collective). */
static inline int rft_mpi_failures(void) {
  int fails = 0;
  MPI_Allreduce(&g_fail, &fails, 1, MPI_INT, MPI_SUM, MPI_COMM_WORLD);
  return fails;
}

/* The end of an MPI test's main: agree on the failures, rank 0 removes the
 * n files and prints the verdict; MPI_Finalize. Returns the exit code. */
static inline int rft_mpi_end(const char *const *files, int n) {
  int fails = rft_mpi_failures();
  MPI_Barrier(MPI_COMM_WORLD);
  if (g_rank == 0) {
    for (int i = 0; i < n; i++) unlink(files[i]);
    printf("%s: %d failed checks\n", fails ? "FAIL" : "ok", fails);
  }
  MPI_Finalize();
  return fails ? 1 : 0;
}

/* Settings for the raw volume file path holding vol, in cells of cell. */
static inline void rft_mpi_raw_settings(rf_mpi_settings *ms, const char *path,
                                        const rf_volume *vol, int cell) {
  const rf_volume_info *vi = rf_volume_get_info(vol);
  rf_mpi_settings_default(ms);
  ms->volume = path;
  ms->hints.have_dims = ms->hints.have_dtype = ms->hints.have_spacing = 1;
  memcpy(ms->hints.dims, vi->dims, sizeof ms->hints.dims);
  memcpy(ms->hints.spacing, vi->spacing, sizeof ms->hints.spacing);
  ms->hints.dtype = vi->dtype;
  ms->cell = cell;
}

#endif /* RAYFRONT_MPI_H */

#endif
