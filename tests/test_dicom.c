/* The DICOM series reader against series pydicom writes (tests/py_fixtures.py):
 * exact voxels and spacing, a render byte-identical to the same voxels given
 * raw, slices ordered by their position along the slice normal (files
 * written in shuffled order under names that sort wrong, and a normal
 * pointing down the patient's z), the rescale giving int16 or float32,
 * several series refused with their UIDs listed and --series choosing one,
 * every uncompressed transfer syntax and RLE Lossless (decoded by GDCM),
 * rf-brick build streaming a series, and the refusals with their lines. */
#include "formats_util.h"
#include "bigfmt_util.h"
#include "pyfix_util.h"

#ifdef RF_HAVE_DICOM

#define NX 13
#define NY 11
#define NZ 9

static const char *tools(void) { return getenv("RF_TOOLS_DIR") ? getenv("RF_TOOLS_DIR") : "tools"; }

/* A volume of type dt whose voxel i is f(i). */
static rf_volume *made(rf_dtype dt, double sx, double sy, double sz, double (*f)(size_t)) {
  rf_volume_info in = {{NX, NY, NZ}, {sx, sy, sz}, dt};
  rf_volume *v = NULL;
  assert_int_equal(rf_volume_create(&v, &in), RF_OK);
  for (size_t i = 0; i < (size_t)NX * NY * NZ; i++) assert_int_equal(rf__store_value(v, i, f(i)), 0);
  return v;
}

static double ct(size_t i) { return (double)((i * 37) % 4096) - 1024; }
static double halves(size_t i) { return (double)((i * 13) % 2000) * 0.5 + 0.25; }
static double wide(size_t i) { return (double)((i * 29) % 20000) * 2; }

/* rf-render with volarg and extra renders the raw voxels of ref exactly as
 * rf-render --dims --dtype --spacing does. */
static void render_same_as_raw(const char *volarg, const char *extra, const rf_volume *ref) {
  const rf_volume_info *in = rf_volume_get_info(ref);
  rft_write(rft_path("ref.raw"), rf_volume_cdata(ref), rf__volume_bytes(ref), NULL, 0);
  char args[2048], err[2048] = "";
  const char *common = "--tf=ramp:0.1,0.9,1 --size=48 --workers=2 --cell=8 --quiet";
  snprintf(args, sizeof args, "--volume=ref.raw --dims=%lld,%lld,%lld --dtype=%s --spacing=%.17g,%.17g,%.17g %s "
           "--output=raw.png", (long long)in->dims[0], (long long)in->dims[1], (long long)in->dims[2],
           rf_dtype_name(in->dtype), in->spacing[0], in->spacing[1], in->spacing[2], common);
  assert_int_equal(bf_render(args, err, sizeof err), 0);
  snprintf(args, sizeof args, "'--volume=%s' %s %s --output=dcm.png", volarg, extra ? extra : "", common);
  int rc = bf_render(args, err, sizeof err);
  if (rc) print_error("rf-render %s: %s\n", volarg, err);
  assert_int_equal(rc, 0);
  size_t n = 0, m = 0;
  uint8_t *a = rft_read_file(rft_path("raw.png"), &n), *b = rft_read_file(rft_path("dcm.png"), &m);
  assert_non_null(a);
  assert_non_null(b);
  assert_true(n > 100);
  assert_int_equal(n, m);
  assert_memory_equal(a, b, n);
  free(a), free(b);
}

static void test_series_exact(void **state) {
  (void)state;
  PF_SKIP_UNLESS_FIXTURES();
  rf_volume *v = made(RF_DTYPE_INT16, 0.5, 0.75, 2.5, ct);
  pf_write("dicom", rft_path("ct"), v, "sx=0.5 sy=0.75 sz=2.5 seed=3");
  bf_same(rft_path("ct"), v, &(rf_read_hints){0});
  render_same_as_raw("ct", NULL, v);
  /* the slice normal down the patient's z: ascending position is still
   * ascending index, though the z coordinates fall */
  pf_write("dicom", rft_path("down"), v, "sx=0.5 sy=0.75 sz=2.5 normal=-z seed=11 prefix=x");
  bf_same(rft_path("down"), v, &(rf_read_hints){0});
  /* the other uncompressed transfer syntaxes */
  pf_write("dicom", rft_path("imp"), v, "sx=0.5 sy=0.75 sz=2.5 syntax=implicit");
  render_same_as_raw("imp", NULL, v);
  pf_write("dicom", rft_path("big"), v, "sx=0.5 sy=0.75 sz=2.5 syntax=big");
  bf_same(rft_path("big"), v, &(rf_read_hints){0});
  /* encapsulated (RLE Lossless): GDCM decodes the slices */
  pf_write("dicom", rft_path("rle"), v, "sx=0.5 sy=0.75 sz=2.5 syntax=rle seed=9");
  bf_same(rft_path("rle"), v, &(rf_read_hints){0});
  render_same_as_raw("rle", NULL, v);
  /* --spacing overrides the headers' */
  rf_read_hints h = bf_hints();
  rf_volume *w = pf_with_spacing(v, 1, 1.25, 1);
  bf_same(rft_path("ct"), w, &h);
  render_same_as_raw("ct", "--spacing=1,1.25,1", w);
  rf_volume_close(&w);
  /* rf-brick build streams the series into a store holding its voxels */
  char cmd[3000];
  snprintf(cmd, sizeof cmd, "'%s/rf-brick' build '%s' -o '%s' --cell=4 >/dev/null 2>&1", tools(), rft_path("ct"),
           rft_path("ct.rfb"));
  assert_int_equal(rft_shell(cmd), 0);
  rf_volume *st = rft_read_ok(rft_path("ct.rfb"), NULL);
  fu_same_volume(st, v);
  rf_volume_close(&st);
  rf_volume_close(&v);
}

/* The type after the rescale: int16 when every value is an integer that
 * fits (from the stored range, or from the values when the range does not
 * decide), else float32. */
static void test_rescale_types(void **state) {
  (void)state;
  PF_SKIP_UNLESS_FIXTURES();
  /* uint16 stored, intercept -1024: the stored range would not fit, the
   * values do */
  rf_volume *v = made(RF_DTYPE_INT16, 1, 1, 1, ct);
  pf_write("dicom", rft_path("u16"), v, "stored=uint16 intercept=-1024");
  rf_volume *got = rft_read_ok(rft_path("u16"), NULL);
  assert_int_equal(rf_volume_get_info(got)->dtype, RF_DTYPE_INT16);
  fu_same_volume(got, v);
  rf_volume_close(&got);
  render_same_as_raw("u16", NULL, v);
  rf_volume_close(&v);
  /* slope 0.5, intercept 0.25: float32 */
  v = made(RF_DTYPE_FLOAT32, 1, 1, 1, halves);
  pf_write("dicom", rft_path("half"), v, "slope=0.5 intercept=0.25");
  got = rft_read_ok(rft_path("half"), NULL);
  assert_int_equal(rf_volume_get_info(got)->dtype, RF_DTYPE_FLOAT32);
  fu_same_volume(got, v);
  rf_volume_close(&got);
  render_same_as_raw("half", NULL, v);
  rf_volume_close(&v);
  /* integers up to 39998: beyond int16, so float32 */
  v = made(RF_DTYPE_FLOAT32, 1, 1, 1, wide);
  pf_write("dicom", rft_path("wide"), v, "slope=2");
  got = rft_read_ok(rft_path("wide"), NULL);
  assert_int_equal(rf_volume_get_info(got)->dtype, RF_DTYPE_FLOAT32);
  fu_same_volume(got, v);
  rf_volume_close(&got);
  rf_volume_close(&v);
}

static void test_several_series(void **state) {
  (void)state;
  PF_SKIP_UNLESS_FIXTURES();
  rf_volume *a = made(RF_DTYPE_INT16, 0.5, 0.5, 1, ct);
  rf_volume *b = made(RF_DTYPE_FLOAT32, 1, 1, 2, halves);
  pf_write("dicom", rft_path("two"), a, "sx=0.5 sy=0.5 sz=1 series=1.2.826.0.1.3680043.8.498.11 prefix=a");
  pf_write("dicom", rft_path("two"), b,
           "sz=2 slope=0.5 intercept=0.25 series=1.2.826.0.1.3680043.8.498.22 prefix=b seed=5");
  char want[2048];
  snprintf(want, sizeof want,
           "%s: 2 DICOM series; choose one with --series=UID: 1.2.826.0.1.3680043.8.498.11 (9 slices, 13x11); "
           "1.2.826.0.1.3680043.8.498.22 (9 slices, 13x11)",
           rft_path("two"));
  bf_refused(rft_path("two"), NULL, RF_EFORMAT, want);
  rf_read_hints h;
  rf_read_hints_default(&h);
  h.series = "1.2.826.0.1.3680043.8.498.22";
  bf_same(rft_path("two"), b, &h);
  h.series = "1.2.826.0.1.3680043.8.498.11";
  bf_same(rft_path("two"), a, &h);
  render_same_as_raw("two", "--series=1.2.826.0.1.3680043.8.498.11", a);
  h.series = "1.2.3";
  snprintf(want, sizeof want,
           "%s: no series 1.2.3 among its 2 DICOM series: 1.2.826.0.1.3680043.8.498.11 (9 slices, 13x11); "
           "1.2.826.0.1.3680043.8.498.22 (9 slices, 13x11)",
           rft_path("two"));
  bf_refused(rft_path("two"), &h, RF_ENOENT, want);
  /* the tools print the list, after the problem */
  char err[2048];
  assert_int_equal(bf_render("--volume=two --size=16 --quiet --output=o.png", err, sizeof err), 1);
  assert_string_equal(err, "rf-render: two: 2 DICOM series; choose one with --series=UID: "
                           "1.2.826.0.1.3680043.8.498.11 (9 slices, 13x11); 1.2.826.0.1.3680043.8.498.22 "
                           "(9 slices, 13x11)\n");
  char cmd[3000];
  snprintf(cmd, sizeof cmd, "cd '%s' && '%s/rf-brick' build two -o b.rfb --series=1.2.826.0.1.3680043.8.498.22 "
           "--cell=4 >/dev/null 2>&1", rft_dir, tools());
  assert_int_equal(rft_shell(cmd), 0);
  rf_volume *st = rft_read_ok(rft_path("b.rfb"), NULL);
  fu_same_volume(st, b);
  rf_volume_close(&st);
  rf_volume_close(&a);
  rf_volume_close(&b);
}

static void test_refusals(void **state) {
  (void)state;
  PF_SKIP_UNLESS_FIXTURES();
  char want[2048], p[1200];
  rf_volume *v = made(RF_DTYPE_INT16, 1, 1, 1, ct);
  pf_write("dicom", rft_path("gap"), v, "sz=2 prefix=s seed=1 skip=4");
  /* one file on its own */
  char **names = NULL;
  size_t n = 0;
  assert_int_equal(rf__list_dir(rft_path("gap"), NULL, &names, &n, want, sizeof want), RF_OK);
  assert_int_equal(n, NZ - 1);
  snprintf(want, sizeof want, "%s: one DICOM file: give the directory of its series instead", names[0]);
  bf_refused(names[0], NULL, RF_EFORMAT, want);
  rf__free_names(names, n);
  /* plane 4 missing: the gaps are uneven (which files border the gap
   * depends on the shuffle, so the line is matched around them) */
  rf_volume *g = NULL;
  char err[1024];
  assert_true(rf_volume_read(rft_path("gap"), NULL, &g, err, sizeof err) == RF_EFORMAT);
  assert_null(g);
  assert_non_null(strstr(err, ": slices not evenly spaced: 4 from "));
  assert_non_null(strstr(err, ", but 2 between the closest (a slice missing?)"));
  assert_null(strchr(err, '\n'));
  /* a directory with DICM files but no image */
  mkdir(rft_path("noimg"), 0700);
  unsigned char pre[140] = {0};
  memcpy(pre + 128, "DICM", 4);
  snprintf(p, sizeof p, "%s/x.dcm", rft_path("noimg"));
  rft_write(p, pre, 132, NULL, 0);
  snprintf(want, sizeof want, "%s: not a sound DICOM file: no file meta information after the DICM magic", p);
  bf_refused(rft_path("noimg"), NULL, RF_EFORMAT, want);
  /* --series where there is no DICOM, --channel on a series */
  rf_read_hints h;
  rf_read_hints_default(&h);
  h.series = "1.2.3";
  char e[512];
  assert_int_equal(rf_volume_write_nrrd(v, rft_path("v.nrrd"), e, sizeof e), RF_OK);
  snprintf(want, sizeof want, "%s: --series=1.2.3, but this is not a DICOM directory", rft_path("v.nrrd"));
  bf_refused(rft_path("v.nrrd"), &h, RF_EINVAL, want);
  pf_write("dicom", rft_path("ok"), v, NULL);
  rf_read_hints_default(&h);
  h.channel = 1;
  snprintf(want, sizeof want, "%s: --channel=1, but this volume has no axis c (only Zarr and OME-Zarr arrays have t and c)",
           rft_path("ok"));
  bf_refused(rft_path("ok"), &h, RF_ERANGE, want);
  /* a bad --series value */
  assert_int_equal(bf_render("--volume=ok --series=", err, sizeof err), 2);
  assert_string_equal(err, "rf-render: --series: '' is not a DICOM UID (1 to 64 characters)\n");
  /* GDCM's module missing (it is loaded on the first DICOM directory):
   * one line naming it and why, exit 1, no output */
  char tool[1100], args[2600];
  rft_outcome r;
  snprintf(tool, sizeof tool, "%s/rf-render", tools());
  snprintf(args, sizeof args, "--volume=%s --size=8 --quiet --output=%s", rft_path("ok"),
           rft_path("o.png"));
  assert_int_equal(setenv("RF_DICOM_MODULE", rft_path("gone.so"), 1), 0);
  rft_exec(tool, args, rft_dir, &r);
  assert_int_equal(unsetenv("RF_DICOM_MODULE"), 0);
  assert_int_equal(r.rc, 1);
  snprintf(want, sizeof want,
           "rf-render: %s: DICOM support could not be loaded (librayfront-dicom.so: %s: cannot "
           "open shared object file: No such file or directory)\n",
           rft_path("ok"), rft_path("gone.so"));
  assert_string_equal(r.err, want);
  assert_int_equal(access(rft_path("o.png"), F_OK), -1);
  rf_volume_close(&v);
}

/* Every prefix (step 5) and 400 random mutations of one slice of a series
 * in each encoding: read or refused cleanly, in one line; never GDCM's
 * assertions (they abort the process), which the framing check keeps away. */
static void test_mutations(void **state) {
  (void)state;
  PF_SKIP_UNLESS_FIXTURES();
  static const char *const syn[] = {"syntax=explicit", "syntax=implicit", "syntax=big"};
  rf_volume *v = made(RF_DTYPE_INT16, 1, 1, 1, ct);
  uint64_t seed = 88172645463325252ull;
  for (int k = 0; k < 3; k++) {
    char dir[64], p[1200];
    snprintf(dir, sizeof dir, "m%d", k);
    pf_write("dicom", rft_path(dir), v, syn[k]);
    char **names = NULL;
    size_t n = 0, len = 0;
    char e[512];
    assert_int_equal(rf__list_dir(rft_path(dir), NULL, &names, &n, e, sizeof e), RF_OK);
    uint8_t *orig = rft_read_file(names[0], &len);
    assert_non_null(orig);
    snprintf(p, sizeof p, "%s", names[0]);
    rf__free_names(names, n);
    uint8_t *b = malloc(len);
    assert_non_null(b);
    for (int round = 0; round < 400 + (int)(len / 5); round++) {
      size_t cut = len;
      memcpy(b, orig, len);
      if (round < (int)(len / 5)) {
        cut = 128 + (size_t)round * 5;
        if (cut >= len) continue;
      } else {
        for (int m = 0; m < 3; m++) {
          seed ^= seed << 13, seed ^= seed >> 7, seed ^= seed << 17;
          size_t at = 128 + (size_t)(seed % (len - 128));
          b[at] = (uint8_t)(seed >> 32);
        }
      }
      rft_write(p, b, cut, NULL, 0);
      rf_volume *g = NULL;
      char err[1024] = "";
      rf_status st = rf_volume_read(rft_path(dir), NULL, &g, err, sizeof err);
      if (st == RF_OK) {
        assert_int_equal(rf_volume_info_check(rf_volume_get_info(g)), RF_OK);
        rf_volume_close(&g);
      } else {
        assert_null(g);
        assert_true(err[0] != '\0');
        assert_null(strchr(err, '\n'));
      }
    }
    rft_write(p, orig, len, NULL, 0);
    free(b), free(orig);
  }
  rf_volume_close(&v);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_series_exact),
      cmocka_unit_test(test_mutations),
      cmocka_unit_test(test_rescale_types),
      cmocka_unit_test(test_several_series),
      cmocka_unit_test(test_refusals),
  };
  return cmocka_run_group_tests(tests, rft_setup, rft_teardown);
}

#else
/* A build without GDCM refuses a DICOM directory in one line. */
static void test_no_dicom(void **state) {
  (void)state;
  char want[1200], p[1200];
  unsigned char pre[140] = {0};
  memcpy(pre + 128, "DICM", 4);
  mkdir(rft_path("dcm"), 0700);
  snprintf(p, sizeof p, "%s/a.dcm", rft_path("dcm"));
  rft_write(p, pre, 132, NULL, 0);
  snprintf(want, sizeof want, "%s: DICOM: this build of RayFront has no DICOM reader (built without GDCM)",
           rft_path("dcm"));
  bf_refused(rft_path("dcm"), NULL, RF_EFORMAT, want);
}

int main(void) {
  const struct CMUnitTest tests[] = {cmocka_unit_test(test_no_dicom)};
  return cmocka_run_group_tests(tests, rft_setup, rft_teardown);
}
#endif
