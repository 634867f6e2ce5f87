/* Helpers shared by the TIFF, HDF5 and Zarr tests: a generated reference
 * volume of any type, its value as a double, and the rf-render check (the
 * same volume given as NRRD renders to a byte-identical PNG). Header-only;
 * include after formats_util.h. */
#ifndef RF_BIGFMT_UTIL_H
#define RF_BIGFMT_UTIL_H

/* A reference volume: rft_volume with spacing (1, 1.25, 1). */
static inline rf_volume *bf_volume(int nx, int ny, int nz, rf_dtype dt) {
  rf_volume *v = rft_volume(nx, ny, nz, dt, 1.0);
  assert_non_null(v);
  return v;
}

/* The bytes of plane k of v. */
static inline const unsigned char *bf_plane(const rf_volume *v, int64_t k) {
  const rf_volume_info *in = rf_volume_get_info(v);
  return (const unsigned char *)rf_volume_cdata(v) +
         (size_t)k * (size_t)in->dims[0] * (size_t)in->dims[1] * rf_dtype_size(in->dtype);
}

/* Run rf-render in the scratch directory; its exit code, stderr in err. */
static inline int bf_render(const char *args, char *err, size_t errlen) {
  char cmd[4096];
  const char *dir = getenv("RF_TOOLS_DIR") ? getenv("RF_TOOLS_DIR") : "tools";
  snprintf(cmd, sizeof cmd, "cd '%s' && '%s/rf-render' %s >out.txt 2>err.txt", rft_dir, dir, args);
  int rc = rft_shell(cmd);
  if (err) rft_slurp(rft_path("err.txt"), err, errlen);
  return rc;
}

/* --volume=volarg (with extra options, e.g. --spacing) renders exactly like
 * ref written as NRRD. */
static inline void bf_render_same(const char *volarg, const char *extra, const rf_volume *ref) {
  char args[2048], err[2048] = "";
  char e[512];
  assert_int_equal(rf_volume_write_nrrd(ref, rft_path("ref.nrrd"), e, sizeof e), RF_OK);
  const char *common = "--tf=ramp:0.1,0.9,1 --size=48 --workers=2 --cell=8 --quiet";
  snprintf(args, sizeof args, "--volume=ref.nrrd %s --output=ref.png", common);
  assert_int_equal(bf_render(args, err, sizeof err), 0);
  snprintf(args, sizeof args, "'--volume=%s' %s %s --output=got.png", volarg, extra ? extra : "",
           common);
  int rc = bf_render(args, err, sizeof err);
  if (rc) print_error("rf-render %s: %s\n", volarg, err);
  assert_int_equal(rc, 0);
  size_t n = 0, m = 0;
  uint8_t *a = rft_read_file(rft_path("ref.png"), &n), *b = rft_read_file(rft_path("got.png"), &m);
  assert_non_null(a);
  assert_non_null(b);
  assert_true(n > 100);
  assert_int_equal(n, m);
  assert_memory_equal(a, b, n);
  free(a), free(b);
}

/* rf_volume_read of path must fail with want and exactly the message msg. */
static inline void bf_refused(const char *path, const rf_read_hints *h, rf_status want,
                              const char *msg) {
  rf_volume *v = NULL;
  char err[1024] = "";
  rf_status s = rf_volume_read(path, h, &v, err, sizeof err);
  if (s != want || strcmp(err, msg))
    print_error("%s: got %s '%s'\n      want %s '%s'\n", path, rf_status_name(s), err,
                rf_status_name(want), msg);
  assert_int_equal(s, want);
  assert_null(v);
  assert_string_equal(err, msg);
  sc_check(path, h, NULL, want);
}

/* Hints with the reference spacing (1, 1.25, 1). */
static inline rf_read_hints bf_hints(void) {
  rf_read_hints h;
  rf_read_hints_default(&h);
  h.have_spacing = 1;
  h.spacing[0] = 1, h.spacing[1] = 1.25, h.spacing[2] = 1;
  return h;
}

/* path reads (with hh, or bf_hints if NULL) as exactly ref. */
static inline void bf_same(const char *path, const rf_volume *ref, const rf_read_hints *hh) {
  rf_read_hints h = hh ? *hh : bf_hints();
  rf_volume *got = rft_read_ok(path, &h);
  fu_same_volume(got, ref);
  rf_volume_close(&got);
}

/* The first cut bytes of b (n bytes), cut = first, first + step, ... < n,
 * written to name in the scratch directory: each read fails cleanly with
 * one line containing sub. */
static inline void bf_cuts_refused(const char *name, const uint8_t *b, size_t n, size_t first,
                                   size_t step, const char *sub) {
  for (size_t cut = first; cut < n; cut += step) {
    rft_write(rft_path(name), b, cut, NULL, 0);
    rf_volume *g = NULL;
    char err[512] = "";
    rf_status s = rf_volume_read(rft_path(name), NULL, &g, err, sizeof err);
    assert_true(s < 0);
    assert_null(g);
    assert_non_null(strstr(err, sub));
    assert_null(strchr(err, '\n'));
    sc_check(rft_path(name), NULL, NULL, s);
  }
}

/* name holding text is refused with RF_EFORMAT and a line containing sub. */
static inline void bf_not_format(const char *name, const char *text, const char *sub) {
  rft_write_text(name, text);
  rf_volume *g = NULL;
  char err[512];
  assert_int_equal(rf_volume_read(rft_path(name), NULL, &g, err, sizeof err), RF_EFORMAT);
  assert_non_null(strstr(err, sub));
}

/* A build without the format's library: name holding magic is refused with
 * RF_EFORMAT and the line "<path>" rest. */
static inline void bf_no_reader(const char *name, const char *magic, const char *rest) {
  char want[1200];
  rft_write_text(name, magic);
  snprintf(want, sizeof want, "%s%s", rft_path(name), rest);
  bf_refused(rft_path(name), NULL, RF_EFORMAT, want);
}

#endif
