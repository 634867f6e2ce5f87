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

#endif
