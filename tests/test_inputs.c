/* Hostile inputs the readers and tools must refuse quickly, with one line:
 * FIFOs wherever a file is read (the volume, a store, the data file a
 * detached header names, under every provider and in rf-brick), compressed
 * data that inflates past the voxels the header promises, and spacings and
 * fields of view outside the limits of rayfront/volume.h and rayfront/view.h.
 *
 * A FIFO with no writer would block a plain open or read forever, so every
 * case runs under alarm() (the library calls) or timeout(1) (the tools): a
 * regression fails instead of hanging the suite. */
#define _GNU_SOURCE
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>
#include <zlib.h>

#include <cmocka.h>

#include "rayfront/rayfront.h"
#include "rayfront/store.h"
#include "disk/rf_disk.h"
#define RFT_TAG "inputs"
#include "rf_test_util.h"

/* Seconds a whole case may take before SIGALRM ends the test program. */
#define CASE_SECONDS 20

/* A zeroed 348-byte NIfTI-1 header into h: a 2x2x2 uint8 volume, unit
 * voxels, the data at offset off, the magic "ni1" or "n+1". */
static void nifti_2cube(unsigned char *h, float off, const char *magic) {
  memset(h, 0, 348);
  int32_t sz = 348;
  int16_t dim[8] = {3, 2, 2, 2, 1, 1, 1, 1}, dt[2] = {2, 8};
  float pix[4] = {1, 1, 1, 1};
  memcpy(h, &sz, 4);
  memcpy(h + 40, dim, sizeof dim);
  memcpy(h + 70, dt, sizeof dt);
  memcpy(h + 76, pix, sizeof pix);
  memcpy(h + 108, &off, 4);
  memcpy(h + 344, magic, 4);
}

static double now_s(void) {
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

static const char *fifo(const char *name) {
  const char *p = rft_path(name);
  unlink(p);
  assert_int_equal(mkfifo(p, 0600), 0);
  return p;
}

/* rf_volume_read and rf_volume_slabs_open of path both fail with want and
 * exactly the line `line`. */
static void read_refused(const char *path, rf_status want, const char *line) {
  rf_volume *v = NULL;
  rf_volume_slabs *sl = NULL;
  char err[1024] = "";
  alarm(CASE_SECONDS);
  rf_status s = rf_volume_read(path, NULL, &v, err, sizeof err);
  if (s != want || strcmp(err, line) != 0)
    fail_msg("read %s: got %s '%s', want %s '%s'", path, rf_status_name(s), err,
             rf_status_name(want), line);
  assert_null(v);
  err[0] = '\0';
  s = rf_volume_slabs_open(path, NULL, &sl, err, sizeof err);
  if (s != want || strcmp(err, line) != 0)
    fail_msg("slabs %s: got %s '%s', want %s '%s'", path, rf_status_name(s), err,
             rf_status_name(want), line);
  assert_null(sl);
  alarm(0);
}

/* ---- FIFOs ---------------------------------------------------------------- */

static void test_fifo_volume_and_store(void **state) {
  (void)state;
  char line[1024];
  const char *names[] = {"fifo.nrrd", "fifo.nii", "fifo.mha", "fifo.raw", "fifo.rfb"};
  for (size_t i = 0; i < sizeof names / sizeof names[0]; i++) {
    const char *p = fifo(names[i]);
    snprintf(line, sizeof line, "%s: not a regular file (a FIFO)", p);
    read_refused(p, RF_EIO, line);
  }
  /* The store itself (rf-brick, the disk and mpi providers open it so). */
  rf_store *st = NULL;
  char err[1024] = "";
  const char *p = rft_path("fifo.rfb");
  alarm(CASE_SECONDS);
  assert_int_equal(rf_store_open(&st, p, NULL, err, sizeof err), RF_EFORMAT);
  alarm(0);
  snprintf(line, sizeof line, "%s: not a regular file (a FIFO)", p);
  assert_string_equal(err, line);
  assert_null(st);
  /* A directory says what it is too (an empty one: no volume in it). */
  const char *dir = rft_path("empty-dir");
  assert_int_equal(mkdir(dir, 0700), 0);
  snprintf(line, sizeof line,
           "%s: not a regular file, nor a volume directory: 0 entries, no zarr.json, .zarray "
           "or .zattrs, no *.tif slices, no DICOM files",
           dir);
  read_refused(dir, RF_EIO, line);
  assert_int_equal(rmdir(dir), 0);
}

static void test_fifo_data_files(void **state) {
  (void)state;
  char line[2048];
  /* NRRD, detached data file */
  const char *data = fifo("nrrd-data.raw");
  const char *hdr = rft_write_text("det.nhdr",
                                   "NRRD0004\ntype: uint8\ndimension: 3\nsizes: 2 2 2\n"
                                   "encoding: raw\ndata file: nrrd-data.raw\n\n");
  snprintf(line, sizeof line, "%s: data file 'nrrd-data.raw' (%s): not a regular file (a FIFO)",
           hdr, data);
  read_refused(hdr, RF_EIO, line);

  /* MetaImage, ElementDataFile */
  data = fifo("mha-data.raw");
  hdr = rft_write_text("det.mhd",
                       "ObjectType = Image\nNDims = 3\nDimSize = 2 2 2\nElementType = MET_UCHAR\n"
                       "ElementDataFile = mha-data.raw\n");
  snprintf(line, sizeof line, "%s: ElementDataFile '%s': not a regular file (a FIFO)", hdr, data);
  read_refused(hdr, RF_EIO, line);

  /* NIfTI-1 pair: the .img beside the .hdr */
  unsigned char h[348];
  nifti_2cube(h, 0, "ni1");
  hdr = rft_path("pair.hdr");
  rft_write(hdr, h, sizeof h, NULL, 0);
  data = fifo("pair.img");
  snprintf(line, sizeof line, "%s: image file %s: not a regular file (a FIFO)", hdr, data);
  read_refused(hdr, RF_EIO, line);
}

/* rf-render under shm and disk, and rf-brick, on FIFOs: one line, exit 1,
 * within timeout(1)'s limit (exit 124 would be the hang). */
static void tool_refuses(const char *tool, const char *args, const char *line) {
  char full[4096], want[4096];
  rft_outcome r;
  snprintf(full, sizeof full, "%d %s %s", CASE_SECONDS, rft_tool(tool), args);
  rft_exec("/usr/bin/timeout", full, rft_dir, &r);
  snprintf(want, sizeof want, "%s\n", line);
  if (r.rc != 1 || strcmp(r.err, want) != 0)
    fail_msg("%s %s: exit %d '%s', want 1 '%s'", tool, args, r.rc, r.err, line);
}

static void test_fifo_tools(void **state) {
  (void)state;
  char line[2048];
  const char *vol = fifo("v.nrrd"), *store = fifo("s.rfb");
  snprintf(line, sizeof line, "rf-render: %s: not a regular file (a FIFO)", vol);
  tool_refuses("rf-render", "--volume=D/v.nrrd --size=8 --quiet --output=D/o.png", line);
  tool_refuses("rf-render", "--provider=shm --volume=D/v.nrrd --size=8 --quiet", line);
  tool_refuses("rf-brick", "build D/v.nrrd -o D/out.rfb",
               (snprintf(line, sizeof line, "rf-brick: %s: not a regular file (a FIFO)", vol),
                line));
  snprintf(line, sizeof line, "rf-render: %s: not a regular file (a FIFO)", store);
  tool_refuses("rf-render", "--provider=disk --volume=D/s.rfb --size=8 --quiet", line);
  tool_refuses("rf-render", "--volume=D/s.rfb --size=8 --quiet", line);
  snprintf(line, sizeof line, "rf-brick: %s: not a regular file (a FIFO)", store);
  tool_refuses("rf-brick", "verify D/s.rfb", line);
  tool_refuses("rf-brick", "info D/s.rfb", line);
  const char *data = fifo("d.raw");
  const char *hdr = rft_write_text("d.nhdr",
                                   "NRRD0004\ntype: uint8\ndimension: 3\nsizes: 2 2 2\n"
                                   "encoding: raw\ndata file: d.raw\n\n");
  snprintf(line, sizeof line,
           "rf-render: %s: data file 'd.raw' (%s): not a regular file (a FIFO)", hdr, data);
  tool_refuses("rf-render", "--volume=D/d.nhdr --size=8 --quiet", line);
  assert_int_equal(access(rft_path("o.png"), F_OK), -1);
  assert_int_equal(access(rft_path("out.rfb"), F_OK), -1);
}

/* ---- compressed data past the promised bytes ------------------------------ */

/* head (nh bytes) then a gzip (wrap 16) or zlib (wrap 0) stream of pre
 * (np bytes) followed by zeros zeros, compressed on the fly: 64 MiB of
 * zeros take about 64 KiB on disk. */
static void deflate_out(z_stream *zs, FILE *f, const void *in, size_t n, int flush) {
  unsigned char out[1 << 16];
  zs->next_in = (unsigned char *)in, zs->avail_in = (uInt)n;
  int r;
  do {
    zs->next_out = out, zs->avail_out = sizeof out;
    r = deflate(zs, flush);
    assert_true(r == Z_OK || r == Z_STREAM_END || r == Z_BUF_ERROR);
    size_t have = sizeof out - zs->avail_out;
    if (have) assert_int_equal(fwrite(out, 1, have, f), have);
  } while (zs->avail_in > 0 || (flush == Z_FINISH && r != Z_STREAM_END));
}

static void write_compressed(const char *path, const void *head, size_t nh, int wrap,
                             const void *pre, size_t np, size_t zeros) {
  static unsigned char in[1 << 20];
  z_stream zs;
  FILE *f = fopen(path, "wb");
  assert_non_null(f);
  if (nh) assert_int_equal(fwrite(head, 1, nh, f), nh);
  memset(&zs, 0, sizeof zs);
  assert_int_equal(deflateInit2(&zs, 1, Z_DEFLATED, 15 + wrap, 8, Z_DEFAULT_STRATEGY), Z_OK);
  deflate_out(&zs, f, pre, np, Z_NO_FLUSH);
  for (size_t left = zeros, k; left > 0; left -= k) {
    k = left < sizeof in ? left : sizeof in;
    deflate_out(&zs, f, in, k, Z_NO_FLUSH);
  }
  deflate_out(&zs, f, NULL, 0, Z_FINISH);
  deflateEnd(&zs);
  assert_int_equal(fclose(f), 0);
}

/* Read path whole and plane by plane: both fail with want and line, fast. */
static void bomb_refused(const char *path, rf_status want, const char *line) {
  rf_volume *v = NULL;
  rf_volume_slabs *sl = NULL;
  unsigned char planes[4096];
  char err[1024] = "";
  double t0 = now_s();
  rf_status s = rf_volume_read(path, NULL, &v, err, sizeof err);
  if (s != want || strcmp(err, line) != 0)
    fail_msg("read %s: got %s '%s', want %s '%s'", path, rf_status_name(s), err,
             rf_status_name(want), line);
  assert_null(v);
  assert_int_equal(rf_volume_slabs_open(path, NULL, &sl, err, sizeof err), RF_OK);
  const rf_volume_info *in = rf_volume_slabs_info(sl);
  assert_true(in->dims[0] * in->dims[1] * in->dims[2] * (int64_t)rf_dtype_size(in->dtype) <=
              (int64_t)sizeof planes);
  s = rf_volume_slabs_read(sl, in->dims[2], planes, err, sizeof err);
  rf_volume_slabs_close(&sl);
  if (s != want || strcmp(err, line) != 0)
    fail_msg("slabs %s: got %s '%s', want %s '%s'", path, rf_status_name(s), err,
             rf_status_name(want), line);
  double dt = now_s() - t0;
  if (dt > 2.0) fail_msg("%s: %.2f s to refuse (the hidden data was inflated)", path, dt);
}

#define HIDDEN (64u << 20) /* 64 MiB of zeros behind an 8-byte volume */

static void test_gzip_past_the_voxels(void **state) {
  (void)state;
  static const char nrrd[] = "NRRD0004\ntype: uint8\ndimension: 3\nsizes: 2 2 2\n"
                             "encoding: gzip\n\n";
  static const char skip[] = "NRRD0004\ntype: uint8\ndimension: 3\nsizes: 2 2 2\n"
                             "encoding: gzip\nbyte skip: 4\n\n";
  static const unsigned char vox[12] = {1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12};
  char line[1024];
  const char *p = rft_path("bomb.nrrd");
  write_compressed(p, nrrd, sizeof nrrd - 1, 16, vox, 8, HIDDEN);
  snprintf(line, sizeof line, "%s: gzip data holds more than the 8 bytes the header promises", p);
  bomb_refused(p, RF_EFORMAT, line);

  /* One byte too many is refused just the same; exactly the bytes is a volume. */
  write_compressed(p, nrrd, sizeof nrrd - 1, 16, vox, 9, 0);
  bomb_refused(p, RF_EFORMAT, line);
  write_compressed(p, nrrd, sizeof nrrd - 1, 16, vox, 8, 0);
  rf_volume *v = NULL;
  char err[512];
  assert_int_equal(rf_volume_read(p, NULL, &v, err, sizeof err), RF_OK);
  assert_memory_equal(rf_volume_cdata(v), vox, 8);
  rf_volume_close(&v);
  /* The byte skip counts among the promised bytes. */
  write_compressed(p, skip, sizeof skip - 1, 16, vox, 12, 0);
  assert_int_equal(rf_volume_read(p, NULL, &v, err, sizeof err), RF_OK);
  assert_memory_equal(rf_volume_cdata(v), vox + 4, 8);
  rf_volume_close(&v);
  write_compressed(p, skip, sizeof skip - 1, 16, vox, 12, HIDDEN);
  snprintf(line, sizeof line, "%s: gzip data holds more than the 12 bytes the header promises",
           p);
  bomb_refused(p, RF_EFORMAT, line);

  /* MetaImage, zlib data inside the header file */
  static const char mha[] = "ObjectType = Image\nNDims = 3\nDimSize = 2 2 2\n"
                            "ElementType = MET_UCHAR\nCompressedData = True\n"
                            "ElementDataFile = LOCAL\n";
  p = rft_path("bomb.mha");
  write_compressed(p, mha, sizeof mha - 1, 0, vox, 8, HIDDEN);
  snprintf(line, sizeof line, "%s: zlib data holds more than the 8 bytes the header promises", p);
  bomb_refused(p, RF_EFORMAT, line);

  /* NIfTI-1 .nii.gz: the whole file is one member; 352 bytes of header and
   * extension flag, then the voxels. */
  unsigned char nii[352 + 8];
  memset(nii, 0, sizeof nii);
  nifti_2cube(nii, 352, "n+1");
  memcpy(nii + 352, vox, 8);
  p = rft_path("bomb.nii.gz");
  write_compressed(p, NULL, 0, 16, nii, sizeof nii, HIDDEN);
  snprintf(line, sizeof line, "%s: gzip data holds more than the 360 bytes the header promises",
           p);
  bomb_refused(p, RF_EFORMAT, line);

  /* rf-render says it in one line, exit 1, no image. */
  p = rft_path("bomb.nrrd");
  write_compressed(p, nrrd, sizeof nrrd - 1, 16, vox, 8, HIDDEN);
  snprintf(line, sizeof line,
           "rf-render: %s: gzip data holds more than the 8 bytes the header promises", p);
  tool_refuses("rf-render", "--volume=D/bomb.nrrd --size=8 --quiet --output=D/o.png", line);
  assert_int_equal(access(rft_path("o.png"), F_OK), -1);
}

/* ---- spacing and field-of-view limits ------------------------------------ */

static void test_spacing_and_fov_limits(void **state) {
  (void)state;
  /* The volume API, the raw hints and rf-render's option agree on the range. */
  rf_volume_info in = {{4, 4, 4}, {1, 1, 1}, RF_DTYPE_UINT8};
  rf_volume *v = NULL;
  const double bad[] = {0, -1, 1e-300, 9.9e-7, 1.0000001e6, 1e300};
  for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
    in.spacing[1] = bad[i];
    assert_int_equal(rf_volume_info_check(&in), RF_ERANGE);
    assert_int_equal(rf_volume_create(&v, &in), RF_ERANGE);
  }
  in.spacing[0] = RF_SPACING_MIN, in.spacing[1] = RF_SPACING_MAX;
  assert_int_equal(rf_volume_info_check(&in), RF_OK);

  unsigned char raw[64] = {0};
  const char *p = rft_path("v.raw");
  rft_write(p, raw, sizeof raw, NULL, 0);
  rf_read_hints h;
  rf_read_hints_default(&h);
  h.have_dims = h.have_dtype = h.have_spacing = 1;
  h.dims[0] = h.dims[1] = h.dims[2] = 4;
  h.dtype = RF_DTYPE_UINT8;
  h.spacing[0] = 1, h.spacing[1] = 1e-300, h.spacing[2] = 1;
  char err[512], line[1024];
  assert_int_equal(rf_volume_read(p, &h, &v, err, sizeof err), RF_ERANGE);
  snprintf(line, sizeof line, "%s: spacing 1e-300 is not a number in [1e-06, 1000000]", p);
  assert_string_equal(err, line);

  /* The camera: [RF_FOV_MIN, RF_FOV_MAX), the same words in the settings check. */
  rf_camera cam;
  rf_camera_default(&cam);
  cam.projection = RF_PROJECTION_PERSPECTIVE;
  const double fovs[] = {0, 1e-300, 1e-6, 9.99e-4, 180};
  for (size_t i = 0; i < sizeof fovs / sizeof fovs[0]; i++) {
    cam.fov = fovs[i];
    assert_int_equal(rf_camera_check(&cam), RF_ERANGE);
  }
  cam.fov = RF_FOV_MIN;
  assert_int_equal(rf_camera_check(&cam), RF_OK);
  rf_render_settings s;
  rf_render_settings_default(&s);
  s.camera = cam;
  s.camera.fov = 1e-6;
  assert_int_equal(rf_render_settings_check(&s, err, sizeof err), RF_ERANGE);
  assert_string_equal(err,
                      "camera out of range (zoom > 0, |elevation| < 90, fov in [0.001, 180))");

  /* The narrowest fov allowed still renders the volume (not black). */
  rf_volume *vol = rft_volume(24, 20, 16, RF_DTYPE_UINT8, 1.0);
  assert_non_null(vol);
  rf_tf *tf = NULL;
  assert_int_equal(rf_tf_parse("ramp:0.1,0.9,1", &tf, NULL, 0), RF_OK);
  assert_int_equal(rf_tf_prepare(tf, s.step), RF_OK);
  s.tf = tf, s.width = s.height = 16, s.workers = 1, s.camera.fov = RF_FOV_MIN;
  s.camera.zoom = 1;
  rf_image *img = NULL;
  rf_worker_stats tot;
  assert_int_equal(rft_render_shm(vol, &s, 8, &img, NULL, &tot), RF_OK);
  assert_true(tot.samples > 0);
  assert_true(rft_coverage(img) > 1.0);
  rf_image_close(&img);
  /* A step so fine that the sample indices from the distant eye would
   * overflow is refused, not rendered black. */
  s.step = 1e-4;
  assert_int_equal(rf_tf_prepare(tf, s.step), RF_OK);
  assert_int_equal(rft_render_shm(vol, &s, 8, &img, NULL, &tot), RF_ERANGE);
  rf_image_close(&img);
  rf_tf_close(&tf);
  rf_volume_close(&vol);

  /* rf-render: exit 2, one line naming the option. */
  rft_outcome r;
  rft_exec(rft_tool("rf-render"), "--volume=D/v.raw --projection=perspective --fov=1e-6", rft_dir,
           &r);
  assert_int_equal(r.rc, 2);
  assert_string_equal(r.err, "rf-render: --fov: '1e-6' is not a number in [0.001, 180)\n");
  rft_exec(rft_tool("rf-render"), "--volume=D/v.raw --dims=4,4,4 --dtype=uint8 --spacing=1e-300,1,1",
           rft_dir, &r);
  assert_int_equal(r.rc, 2);
  assert_string_equal(r.err,
                      "rf-render: --spacing: '1e-300,1,1' is not a number in [1e-06, 1000000]\n");
}

/* ---- volume identities ----------------------------------------------------- */

static void test_identities(void **state) {
  (void)state;
  uint8_t a[32], b[32], c[32];
  char err[512];
  /* A file: a copy has its identity, a change of one sampled byte does not. */
  rf_volume *vol = rft_volume(40, 36, 30, RF_DTYPE_UINT16, 1.0);
  assert_non_null(vol);
  char e2[512];
  assert_int_equal(rf_volume_write_nrrd(vol, rft_path("i1.nrrd"), e2, sizeof e2), RF_OK);
  size_t n;
  uint8_t *bytes = rft_read_file(rft_path("i1.nrrd"), &n);
  assert_non_null(bytes);
  assert_int_equal(rft_write_file(rft_path("i2.nrrd"), bytes, n), 0);
  bytes[n - 1] ^= 1; /* the last bytes are sampled */
  assert_int_equal(rft_write_file(rft_path("i3.nrrd"), bytes, n), 0);
  free(bytes);
  assert_int_equal(rf_volume_identity(rft_path("i1.nrrd"), a, err, sizeof err), RF_OK);
  assert_int_equal(rf_volume_identity(rft_path("i2.nrrd"), b, err, sizeof err), RF_OK);
  assert_int_equal(rf_volume_identity(rft_path("i3.nrrd"), c, err, sizeof err), RF_OK);
  assert_memory_equal(a, b, 32);
  assert_memory_not_equal(a, c, 32);
  assert_int_equal(rf_volume_identity(rft_path("absent.nrrd"), a, err, sizeof err), RF_ENOENT);
  alarm(CASE_SECONDS);
  assert_int_equal(rf_volume_identity(fifo("id.nrrd"), a, err, sizeof err), RF_EIO);
  alarm(0);
  assert_non_null(strstr(err, "not a regular file (a FIFO)"));

  /* A store: the disk provider's identity method is the store's identity;
   * another store of the same shape differs. */
  assert_int_equal(rft_store(rft_path("i1.rfb"), vol, 8, 1), RF_OK);
  ((uint16_t *)rf_volume_data(vol))[77] ^= 1;
  assert_int_equal(rft_store(rft_path("i2.rfb"), vol, 8, 1), RF_OK);
  rf_store *st = NULL;
  assert_int_equal(rf_store_open(&st, rft_path("i1.rfb"), NULL, err, sizeof err), RF_OK);
  rf_disk_config cfg;
  rf_disk_config_default(&cfg);
  cfg.store = st;
  rf_provider *p = NULL;
  assert_int_equal(rf_provider_open(&p, &rf_disk_methods, &cfg), RF_OK);
  const rf_provider_methods *m = rf_provider_get_methods(p);
  assert_true(m->version >= 2 && m->identity);
  assert_int_equal(m->identity(rf_provider_state(p), a), RF_OK);
  rf_store_identity(st, b);
  assert_memory_equal(a, b, 32);
  assert_int_equal(rf_volume_identity(rft_path("i1.rfb"), c, err, sizeof err), RF_OK);
  assert_memory_equal(a, c, 32);
  assert_int_equal(rf_volume_identity(rft_path("i2.rfb"), c, err, sizeof err), RF_OK);
  assert_memory_not_equal(a, c, 32);
  rf_provider_close(&p);
  rf_store_close(&st);
  rf_volume_close(&vol);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_fifo_volume_and_store),
      cmocka_unit_test(test_fifo_data_files),
      cmocka_unit_test(test_fifo_tools),
      cmocka_unit_test(test_gzip_past_the_voxels),
      cmocka_unit_test(test_spacing_and_fov_limits),
      cmocka_unit_test(test_identities),
  };
  return cmocka_run_group_tests(tests, rft_setup, rft_teardown);
}
