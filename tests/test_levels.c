/* Resolution levels (a pyramid in one brick store, format version 2):
 * every level's cells are bit-identical to cells cut from a reference
 * downsample computed here (2x2x2 mean, clamped at odd ends, integers
 * rounded half up, every dtype); the file does not depend on how planes are
 * fed or on the thread count; a level renders through disk, through shm and
 * through the unbricked reference caster (on the reference downsample) to
 * the same bits, thrashless; a version-1 store (the old layout) still opens
 * and renders the same; rf_level_pick chooses the coarsest level whose voxel
 * fits a pixel, exactly at the boundary and in perspective; and every bad
 * --levels / --level gets its one line.
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <cmocka.h>

#define RFT_TAG "levels"

#include "rf_test_util.h"
#include "store/store_internal.h"

/* ---- the reference downsample ------------------------------------------ */

static double voxel(const rf_volume *v, int64_t i, int64_t j, int64_t k) {
  const rf_volume_info *in = rf_volume_get_info(v);
  if (i >= in->dims[0]) i = in->dims[0] - 1;
  if (j >= in->dims[1]) j = in->dims[1] - 1;
  if (k >= in->dims[2]) k = in->dims[2] - 1;
  size_t o = (size_t)i + (size_t)in->dims[0] * ((size_t)j + (size_t)in->dims[1] * (size_t)k);
  const void *d = rf_volume_cdata(v);
  switch (in->dtype) {
    case RF_DTYPE_UINT8: return ((const uint8_t *)d)[o];
    case RF_DTYPE_UINT16: return ((const uint16_t *)d)[o];
    case RF_DTYPE_INT16: return ((const int16_t *)d)[o];
    case RF_DTYPE_FLOAT32: return ((const float *)d)[o];
  }
  return 0;
}

/* One level down, by the definition: dims ceil(d/2), spacing keeping the box,
 * each voxel the mean of its 2x2x2 block (indices clamped), integers
 * floor(mean + 1/2), floats the double sum (x fastest, then y, then z) / 8. */
static rf_volume *down(const rf_volume *v) {
  const rf_volume_info *in = rf_volume_get_info(v);
  rf_volume_info o = *in;
  for (int a = 0; a < 3; a++) {
    o.dims[a] = (in->dims[a] + 1) / 2;
    o.spacing[a] = in->spacing[a] * (double)in->dims[a] / (double)o.dims[a];
  }
  rf_volume *r = NULL;
  assert_int_equal(rf_volume_create(&r, &o), RF_OK);
  void *d = rf_volume_data(r);
  for (int64_t k = 0; k < o.dims[2]; k++)
    for (int64_t j = 0; j < o.dims[1]; j++)
      for (int64_t i = 0; i < o.dims[0]; i++) {
        double s = 0;
        for (int c = 0; c < 2; c++)
          for (int b = 0; b < 2; b++)
            for (int a = 0; a < 2; a++) s += voxel(v, 2 * i + a, 2 * j + b, 2 * k + c);
        size_t at = (size_t)i + (size_t)o.dims[0] * ((size_t)j + (size_t)o.dims[1] * (size_t)k);
        switch (o.dtype) {
          case RF_DTYPE_UINT8: ((uint8_t *)d)[at] = (uint8_t)floor(s / 8 + 0.5); break;
          case RF_DTYPE_UINT16: ((uint16_t *)d)[at] = (uint16_t)floor(s / 8 + 0.5); break;
          case RF_DTYPE_INT16: ((int16_t *)d)[at] = (int16_t)floor(s / 8 + 0.5); break;
          case RF_DTYPE_FLOAT32: ((float *)d)[at] = (float)(s / 8); break;
        }
      }
  return r;
}

static rf_status write_store(const char *path, const rf_volume *v, int cell, int levels,
                             int threads, int version, char *err) {
  rf_store_writer_settings s;
  rf_store_writer_settings_default(&s);
  s.cell = cell;
  s.levels = levels;
  s.threads = threads;
  s.format_version = version;
  return rf_store_write_volume(path, v, &s, err, 512);
}

/* Level l of the store at path holds exactly the cells of ref. */
static void level_equals(const char *path, int l, const rf_volume *ref, int cell) {
  rf_store *d = NULL;
  rf_grid g;
  char err[512];
  assert_int_equal(rf_store_open_level(&d, path, l, NULL, err, sizeof err), RF_OK);
  const rf_volume_info *in = rf_volume_get_info(ref);
  assert_int_equal(rf_grid_init(&g, in, cell), RF_OK);
  assert_memory_equal(&g, rf_store_grid(d), sizeof g);
  rf_store_info si;
  rf_store_get_info(d, &si);
  assert_int_equal(si.level, l);
  assert_memory_equal(si.volume.dims, in->dims, sizeof in->dims);
  assert_memory_equal(si.volume.spacing, in->spacing, sizeof in->spacing);
  float *want = malloc(g.cell_values * sizeof(float)), *got = malloc(g.cell_values * sizeof(float));
  for (int64_t c = 0; c < g.cells_total; c++) {
    assert_int_equal(rf_cell_extract(&g, in->dtype, rf_volume_cdata(ref), 0, in->dims[2], c, want),
                     RF_OK);
    assert_int_equal(rf_store_read_cell(d, c, got, err, sizeof err), RF_OK);
    if (memcmp(want, got, g.cell_values * sizeof(float)) != 0)
      fail_msg("level %d cell %lld differs from the reference downsample", l, (long long)c);
  }
  int64_t bad = -1;
  assert_int_equal(rf_store_verify(d, NULL, NULL, &bad, err, sizeof err), RF_OK);
  assert_int_equal(bad, 0);
  free(want);
  free(got);
  rf_store_close(&d);
}

/* ---- the pyramid's voxels ---------------------------------------------- */

static void every_level_is_the_reference_downsample(void **state) {
  (void)state;
  const rf_dtype types[] = {RF_DTYPE_UINT8, RF_DTYPE_UINT16, RF_DTYPE_INT16, RF_DTYPE_FLOAT32};
  const int cells[] = {2, 4, 7};
  char err[512];
  const char *path = rft_path("pyr.rfb");
  for (int t = 0; t < 4; t++) {
    rf_volume *v = rft_volume(23, 12, 9, types[t], 0.75); /* odd, even and odd axes */
    for (size_t c = 0; c < sizeof cells / sizeof *cells; c++) {
      int n = rf_levels_max(rf_volume_get_info(v)->dims); /* 23 12 6 3 2 1: 6 levels */
      assert_int_equal(n, 6);
      assert_int_equal(write_store(path, v, cells[c], n, 1 + (int)c, 0, err), RF_OK);
      rf_store *d = NULL;
      rf_store_info si;
      assert_int_equal(rf_store_open(&d, path, NULL, err, sizeof err), RF_OK);
      rf_store_get_info(d, &si);
      assert_int_equal(si.version, 2);
      assert_int_equal(si.levels, n);
      rf_volume *ref = rft_volume(23, 12, 9, types[t], 0.75);
      const double *sp0 = rf_volume_get_info(v)->spacing;
      for (int l = 0; l < n; l++) {
        const rf_volume_info *ri = rf_volume_get_info(ref);
        rf_store_level_info li;
        assert_int_equal(rf_store_get_level_info(d, l, &li), RF_OK);
        assert_memory_equal(li.dims, ri->dims, sizeof li.dims);
        for (int a = 0; a < 3; a++) /* the world box is level 0's, to the bit */
          assert_true(li.spacing[a] == sp0[a] * (23.0 * (a == 0) + 12.0 * (a == 1) + 9.0 * (a == 2)) /
                                           (double)li.dims[a]);
        level_equals(path, l, ref, cells[c]);
        if (l > 0) { /* and the store's own check of the filter agrees */
          rf_store *f = NULL, *k = NULL;
          int64_t bad = -1;
          assert_int_equal(rf_store_open_level(&f, path, l - 1, NULL, err, sizeof err), RF_OK);
          assert_int_equal(rf_store_open_level(&k, path, l, NULL, err, sizeof err), RF_OK);
          assert_int_equal(rf_store_verify_filter(f, k, NULL, NULL, &bad, err, sizeof err), RF_OK);
          assert_int_equal(bad, 0);
          rf_store_close(&f);
          rf_store_close(&k);
        }
        rf_volume *next = l + 1 < n ? down(ref) : NULL;
        rf_volume_close(&ref);
        ref = next;
      }
      rf_store_level_info li;
      assert_int_equal(rf_store_get_level_info(d, n, &li), RF_ERANGE);
      assert_int_equal(rf_store_get_level_info(d, -1, &li), RF_ERANGE);
      rf_store_close(&d);
    }
    rf_volume_close(&v);
  }
}

/* Rounding on purpose: 8 voxels summing to k + 4 (a half) round up; int16
 * halves round up too (towards +inf: -1.5 -> -1). */
static void integer_means_round_half_up(void **state) {
  (void)state;
  const char *path = rft_path("round.rfb");
  char err[512];
  rf_volume_info in = {{2, 2, 2}, {1, 1, 1}, RF_DTYPE_INT16};
  const int16_t cases[][8] = {{0, 0, 0, 0, 0, 0, 0, 4},       /* 0.5 -> 1 */
                              {0, 0, 0, 0, 0, 0, 0, 3},       /* 0.375 -> 0 */
                              {0, 0, 0, 0, 0, 0, 0, -12},     /* -1.5 -> -1 */
                              {0, 0, 0, 0, 0, 0, 0, -13},     /* -1.625 -> -2 */
                              {-32768, -32768, -32768, -32768, -32768, -32768, -32768, -32768},
                              {32767, 32767, 32767, 32767, 32767, 32767, 32767, 32767}};
  const float want[] = {1, 0, -1, -2, -32768, 32767};
  for (size_t i = 0; i < sizeof want / sizeof *want; i++) {
    rf_volume *v = NULL;
    assert_int_equal(rf_volume_create(&v, &in), RF_OK);
    memcpy(rf_volume_data(v), cases[i], sizeof cases[i]);
    assert_int_equal(write_store(path, v, 2, 2, 1, 0, err), RF_OK);
    rf_store *d = NULL;
    assert_int_equal(rf_store_open_level(&d, path, 1, NULL, err, sizeof err), RF_OK);
    float lo, hi;
    rf_store_cell_range(d, 0, &lo, &hi);
    assert_true(lo == want[i] && hi == want[i]);
    rf_store_close(&d);
    rf_volume_close(&v);
  }
}

/* The same bytes however the planes come, and whatever the thread count. */
static void the_file_depends_only_on_the_planes(void **state) {
  (void)state;
  char err[512];
  rf_volume *v = rft_volume(21, 18, 19, RF_DTYPE_UINT16, 1);
  const rf_volume_info *in = rf_volume_get_info(v);
  const char *a = rft_path("whole.rfb"), *b = rft_path("planes.rfb");
  assert_int_equal(write_store(a, v, 4, RF_STORE_LEVELS_AUTO, 3, 0, err), RF_OK);
  rf_store_writer_settings s;
  rf_store_writer_settings_default(&s);
  s.cell = 4;
  s.levels = RF_STORE_LEVELS_AUTO;
  s.threads = 1;
  rf_store_writer *w = NULL;
  assert_int_equal(rf_store_writer_open(&w, b, in, &s, err, sizeof err), RF_OK);
  size_t plane = (size_t)in->dims[0] * (size_t)in->dims[1] * 2;
  const uint8_t *p = rf_volume_cdata(v);
  for (int64_t z = 0, k = 1; z < in->dims[2]; z += k, k = k % 3 + 1) {
    int64_t nz = z + k > in->dims[2] ? in->dims[2] - z : k;
    assert_int_equal(rf_store_writer_put(w, p + (size_t)z * plane, nz, err, sizeof err), RF_OK);
  }
  assert_int_equal(rf_store_writer_finish(w, err, sizeof err), RF_OK);
  rf_store_writer_close(&w);
  size_t na, nb;
  uint8_t *ba = rft_read_file(a, &na), *bb = rft_read_file(b, &nb);
  assert_true(na == nb && memcmp(ba, bb, na) == 0);
  free(ba);
  free(bb);
  rf_store *d = NULL;
  rf_store_info si;
  assert_int_equal(rf_store_open(&d, a, NULL, err, sizeof err), RF_OK);
  rf_store_get_info(d, &si);
  assert_int_equal(si.levels, 4); /* 21 -> 11 -> 6 -> 3 <= 4 */
  rf_store_close(&d);
  rf_volume_close(&v);
}

/* verify_filter finds a coarse level that is not the mean of the one above:
 * level 1 of a store built from a volume with one voxel changed, against
 * level 0 of the original. */
static void verify_filter_finds_a_wrong_mean(void **state) {
  (void)state;
  char err[512], want[900];
  rf_volume *v = rft_volume(13, 10, 9, RF_DTYPE_UINT16, 1);
  rf_volume *w = rft_volume(13, 10, 9, RF_DTYPE_UINT16, 1);
  /* Voxel (12, 9, 8): the last of odd x and z, so the mean of its coarse
   * voxel (6, 4, 4) counts it four times (the clamp, twice): +800 moves that
   * mean by 400. */
  size_t at = 12 + 13 * (9 + 10 * (size_t)8);
  ((uint16_t *)rf_volume_data(w))[at] += 800;
  const char *a = rft_path("fa.rfb"), *b = rft_path("fb.rfb");
  assert_int_equal(write_store(a, v, 4, 2, 1, 0, err), RF_OK);
  assert_int_equal(write_store(b, w, 4, 2, 1, 0, err), RF_OK);
  rf_store *f = NULL, *k = NULL, *k0 = NULL;
  assert_int_equal(rf_store_open_level(&f, a, 0, NULL, err, sizeof err), RF_OK);
  assert_int_equal(rf_store_open_level(&k, b, 1, NULL, err, sizeof err), RF_OK);
  int64_t bad = -1;
  assert_int_equal(rf_store_verify_filter(f, k, NULL, NULL, &bad, err, sizeof err), RF_ECORRUPT);
  assert_int_equal(bad, 1);
  rf_store *kk = NULL;
  assert_int_equal(rf_store_open_level(&kk, a, 1, NULL, NULL, 0), RF_OK);
  float *cell = malloc(rf_store_grid(kk)->cell_values * sizeof(float));
  assert_int_equal(rf_store_read_cell(kk, rf_store_grid(kk)->cells_total - 1, cell, NULL, 0), RF_OK);
  const int D = rf_store_grid(kk)->cell_dim, G = rf_store_grid(kk)->ghost;
  float mean = cell[(6 - 4 + G) + D * ((4 - 4 + G) + D * (4 - 4 + G))]; /* (6,4,4) in cell (1,1,1) */
  snprintf(want, sizeof want,
           "%s: level 1 cell 7: voxel (6, 4, 4) is %.9g, but the mean of level 0 is %.9g", b,
           mean + 400, mean);
  assert_string_equal(err, want);
  free(cell);
  rf_store_close(&kk);
  /* Two levels that do not fit: refused. */
  assert_int_equal(rf_store_open_level(&k0, b, 0, NULL, err, sizeof err), RF_OK);
  assert_int_equal(rf_store_verify_filter(f, k0, NULL, NULL, &bad, err, sizeof err), RF_EINVAL);
  snprintf(want, sizeof want, "%s: level 0 is not one level below %s level 0", b, a);
  assert_string_equal(err, want);
  rf_store_close(&f);
  rf_store_close(&k);
  rf_store_close(&k0);
  rf_volume_close(&v);
  rf_volume_close(&w);
}

static void level_counts(void **state) {
  (void)state;
  const int64_t a[3] = {64, 64, 64}, b[3] = {8, 8, 8}, c[3] = {9, 1, 1}, one[3] = {1, 1, 1},
                e[3] = {1, 1, 1000};
  assert_int_equal(rf_levels_auto(a, 8), 4); /* 64 32 16 8 */
  assert_int_equal(rf_levels_auto(b, 8), 1);
  assert_int_equal(rf_levels_auto(c, 8), 2);
  assert_int_equal(rf_levels_max(a), 7); /* down to 1 */
  assert_int_equal(rf_levels_max(one), 1);
  assert_int_equal(rf_levels_max(e), 11);
  rf_volume_info in = {{5, 4, 3}, {1, 2, 3}, RF_DTYPE_UINT8}, out;
  assert_int_equal(rf_level_info(&in, 2, &out), RF_OK);
  assert_true(out.dims[0] == 2 && out.dims[1] == 1 && out.dims[2] == 1);
  assert_true(out.spacing[0] == 2.5 && out.spacing[1] == 8 && out.spacing[2] == 9);
  assert_int_equal(rf_level_info(&in, -1, &out), RF_ERANGE);
  assert_int_equal(rf_level_info(&in, RF_STORE_MAX_LEVELS, &out), RF_ERANGE);
  rf_volume_info far = {{64, 64, 64}, {4e5, 1, 1}, RF_DTYPE_UINT8}; /* 1.6e6 > RF_SPACING_MAX */
  assert_int_equal(rf_level_info(&far, 1, &out), RF_OK);
  assert_int_equal(rf_level_info(&far, 2, &out), RF_ERANGE);
}

static void bad_levels_are_refused(void **state) {
  (void)state;
  char err[512], want[700];
  rf_volume *v = rft_volume(8, 8, 8, RF_DTYPE_UINT8, 1);
  const char *path = rft_path("bad.rfb");
  assert_int_equal(write_store(path, v, 4, 5, 1, 0, err), RF_ERANGE);
  snprintf(want, sizeof want,
           "%s: 5 levels asked for, but a 8x8x8 volume has at most 4 (down to one voxel)", path);
  assert_string_equal(err, want);
  assert_int_equal(write_store(path, v, 4, 33, 1, 0, err), RF_ERANGE);
  assert_string_equal(err, "33 levels asked for: want 1..32 or auto");
  assert_int_equal(write_store(path, v, 4, -2, 1, 0, err), RF_ERANGE);
  assert_int_equal(write_store(path, v, 4, 2, 1, 1, err), RF_EINVAL);
  assert_string_equal(err, "format version 1 holds one level, not 2");
  assert_int_equal(write_store(path, v, 4, 1, 1, 3, err), RF_ERANGE);
  assert_int_equal(access(path, F_OK), -1);
  /* Spacing that a coarser level would push past the readers' limit. */
  rf_volume_info far = {{64, 64, 64}, {4e5, 1, 1}, RF_DTYPE_UINT8};
  rf_volume *fv = NULL;
  assert_int_equal(rf_volume_create(&fv, &far), RF_OK);
  assert_int_equal(write_store(path, fv, 8, 3, 1, 0, err), RF_ERANGE);
  assert_non_null(strstr(err, "level 2 of a 64x64x64 volume is unusable"));
  assert_int_equal(access(path, F_OK), -1);
  rf_volume_close(&fv);
  /* A level past the store's: one line naming the count. */
  assert_int_equal(write_store(path, v, 4, 3, 1, 0, err), RF_OK);
  rf_store *d = NULL;
  assert_int_equal(rf_store_open_level(&d, path, 3, NULL, err, sizeof err), RF_ERANGE);
  snprintf(want, sizeof want, "%s: level 3 asked for, but the store has 3 levels (0..2)", path);
  assert_string_equal(err, want);
  assert_null(d);
  assert_int_equal(rf_store_open_level(&d, path, -1, NULL, err, sizeof err), RF_ERANGE);
  rf_volume_close(&v);
}

/* ---- a level from its own slice of the index ---------------------------- */

/* index_slice: each level opened from its slice of the index alone is the
 * level a full open gives (summary, identity, every cell). A bad entry in
 * the slice is refused in one line naming the level and cell; a bad entry
 * in another level, which the full open's checksum refuses, is not read. */
static void a_level_slice_is_the_level(void **state) {
  (void)state;
  char err[512], want[700];
  rf_volume *v = rft_volume(23, 12, 9, RF_DTYPE_UINT16, 0.75);
  const char *path = rft_path("slice.rfb");
  assert_int_equal(write_store(path, v, 4, 4, 1, 0, err), RF_OK);
  rf_store_open_settings os;
  rf_store_open_settings_default(&os);
  os.index_slice = 1;
  int64_t first[4], at = 0;
  for (int l = 0; l < 4; l++) {
    rf_store *f = NULL, *p = NULL;
    assert_int_equal(rf_store_open_level(&f, path, l, NULL, err, sizeof err), RF_OK);
    assert_int_equal(rf_store_open_level(&p, path, l, &os, err, sizeof err), RF_OK);
    assert_memory_equal(rf_store_grid(f), rf_store_grid(p), sizeof(rf_grid));
    rf_store_info a, b;
    rf_store_get_info(f, &a);
    rf_store_get_info(p, &b);
    assert_int_equal(a.level, l);
    assert_int_equal(b.level, l);
    assert_int_equal(a.levels, b.levels);
    assert_int_equal(a.cells_total, b.cells_total);
    assert_true(a.compressed_bytes == b.compressed_bytes && a.raw_bytes == b.raw_bytes);
    assert_true(a.max_frame_bytes == b.max_frame_bytes && a.constant_cells == b.constant_cells);
    assert_true(a.value_lo == b.value_lo && a.value_hi == b.value_hi);
    uint8_t ia[32], ib[32];
    rf_store_identity(f, ia);
    rf_store_identity(p, ib);
    assert_memory_equal(ia, ib, sizeof ia);
    const rf_grid *g = rf_store_grid(f);
    const size_t n = g->cell_values * sizeof(uint16_t);
    uint8_t *ca = malloc(n), *cb = malloc(n);
    for (int64_t c = 0; c < g->cells_total; c++) {
      assert_int_equal(rf_store_read_cell_native(f, c, ca, err, sizeof err), RF_OK);
      assert_int_equal(rf_store_read_cell_native(p, c, cb, err, sizeof err), RF_OK);
      assert_memory_equal(ca, cb, n);
    }
    free(ca);
    free(cb);
    first[l] = at;
    at += g->cells_total;
    rf_store_close(&f);
    rf_store_close(&p);
  }
  /* Level 1's first entry made unreadable (no raw size is all ones). */
  int fd = open(path, O_WRONLY);
  assert_true(fd >= 0);
  uint8_t junk[RF__STORE_ENTRY_SIZE];
  memset(junk, 0xff, sizeof junk);
  assert_int_equal(pwrite(fd, junk, sizeof junk,
                          (off_t)(RF__STORE_HEADER_SIZE + first[1] * RF__STORE_ENTRY_SIZE)),
                   (ssize_t)sizeof junk);
  close(fd);
  rf_store *d = NULL;
  assert_int_equal(rf_store_open_level(&d, path, 1, &os, err, sizeof err), RF_ECORRUPT);
  snprintf(want, sizeof want, "%s: level 1 cell 0: bad index entry", path);
  assert_string_equal(err, want);
  assert_null(d);
  assert_int_equal(rf_store_open_level(&d, path, 2, NULL, err, sizeof err), RF_ECORRUPT);
  assert_non_null(strstr(err, "index (offset 128"));
  assert_non_null(strstr(err, "checksum mismatch"));
  assert_int_equal(rf_store_open_level(&d, path, 2, &os, err, sizeof err), RF_OK);
  uint16_t cell[8 * 8 * 8]; /* 4 voxels and 2 ghosts a side */
  assert_int_equal((size_t)rf_store_grid(d)->cell_values, sizeof cell / sizeof cell[0]);
  assert_int_equal(rf_store_read_cell_native(d, 0, cell, err, sizeof err), RF_OK);
  rf_store_close(&d);
  rf_volume_close(&v);
}

/* ---- version 1 ---------------------------------------------------------- */

/* The old writer path makes the version-1 layout: byte for byte a one-level
 * version-2 store but for the version, the word at 120 (flags 0 / levels 1)
 * and the header CRC. It opens, reads and renders the same. */
static void version_1_still_opens_and_renders_the_same(void **state) {
  (void)state;
  char err[512];
  rf_volume *v = rft_volume(19, 16, 13, RF_DTYPE_UINT8, 1);
  const char *p1 = rft_path("v1.rfb"), *p2 = rft_path("v2.rfb"), *pp = rft_path("v2p.rfb");
  assert_int_equal(write_store(p1, v, 4, 1, 2, 1, err), RF_OK);
  assert_int_equal(write_store(p2, v, 4, 1, 2, 0, err), RF_OK);
  assert_int_equal(write_store(pp, v, 4, 3, 2, 0, err), RF_OK);
  size_t n1, n2;
  uint8_t *b1 = rft_read_file(p1, &n1), *b2 = rft_read_file(p2, &n2);
  assert_true(n1 == n2);
  assert_int_equal(b1[8], 1);
  assert_int_equal(b2[8], 2);
  assert_int_equal(b1[120], 0);
  assert_int_equal(b2[120], 1);
  for (size_t i = 0; i < n1; i++)
    if (b1[i] != b2[i] && i != 8 && i != 120 && (i < 124 || i > 127))
      fail_msg("byte %zu differs between versions 1 and 2", i);
  free(b1);
  free(b2);
  rf_store *d = NULL;
  rf_store_info si;
  assert_int_equal(rf_store_open(&d, p1, NULL, err, sizeof err), RF_OK);
  rf_store_get_info(d, &si);
  assert_true(si.version == 1 && si.levels == 1 && si.level == 0);
  rf_store_close(&d);
  assert_int_equal(rf_store_open_level(&d, p1, 1, NULL, err, sizeof err), RF_ERANGE);
  level_equals(p1, 0, v, 4);
  /* Renders: v1, v2 and the pyramid's level 0 through disk, and the
   * reference caster, to the same bits. */
  rf_tf *tf = NULL;
  assert_int_equal(rf_tf_parse("ramp:0.1,0.9,1", &tf, NULL, 0), RF_OK);
  rf_tf_set_range(tf, 0, 255);
  rf_tf_prepare(tf, 0.5);
  rf_render_settings s;
  rf_render_settings_default(&s);
  s.tf = tf, s.width = 40, s.height = 33, s.step = 0.5, s.workers = 2, s.cache_cells = 3;
  rf_image *ref = NULL, *img = NULL;
  assert_int_equal(rf_image_create(&ref, 40, 33, 1), RF_OK);
  assert_int_equal(rf_image_create(&img, 40, 33, 1), RF_OK);
  assert_int_equal(rf_render_reference(&s, v, ref), RF_OK);
  const char *paths[] = {p1, p2, pp};
  for (int i = 0; i < 3; i++) {
    rf_renderer *r = rft_renderer(NULL, paths[i], 4);
    assert_non_null(r);
    assert_int_equal(rf_renderer_render(r, &s, img, NULL, err, sizeof err), RF_OK);
    assert_true(rft_same_image(img, ref));
    rf_renderer_close(&r);
  }
  assert_true(rft_coverage(ref) > 10);
  rf_image_close(&ref);
  rf_image_close(&img);
  rf_tf_close(&tf);
  rf_volume_close(&v);
}

/* ---- rendering a level -------------------------------------------------- */

static rf_renderer *open_level(const char *provider, const char *path, int level, int cell,
                               int workers) {
  rf_renderer_settings rs;
  rf_renderer *r = NULL;
  char err[512];
  rf_renderer_settings_default(&rs);
  rs.provider = provider;
  rs.volume = path;
  rs.hints.level = level;
  rs.cell = cell;
  rs.cell_given = 1;
  rs.workers = workers;
  if (rf_renderer_open(&r, &rs, err, sizeof err) != RF_OK) fail_msg("open: %s", err);
  return r;
}

/* Level N: disk, shm on the store's level (two cell sizes for shm: it cuts
 * its own cells), and the reference caster on the downsample computed here,
 * all the same bits, for each traversal and worker count; the disk sweep of
 * the ray-front never loads a cell twice (one cache slot). */
static void a_level_renders_the_same_everywhere(void **state) {
  (void)state;
  char err[512];
  rf_volume *v = rft_volume(30, 26, 22, RF_DTYPE_UINT16, 1);
  const char *path = rft_path("render.rfb");
  assert_int_equal(write_store(path, v, 4, 3, 2, 0, err), RF_OK);
  rf_tf *tf = NULL;
  double lo, hi;
  rf_volume_minmax(v, &lo, &hi);
  assert_int_equal(rf_tf_parse("ramp:0.1,0.9,1", &tf, NULL, 0), RF_OK);
  rf_tf_set_range(tf, lo, hi);
  rf_tf_prepare(tf, 0.5);
  rf_volume *ref = rft_volume(30, 26, 22, RF_DTYPE_UINT16, 1);
  for (int l = 0; l < 3; l++) {
    rf_render_settings s;
    rf_render_settings_default(&s);
    s.tf = tf, s.width = 37, s.height = 29, s.step = 0.5, s.cache_cells = 1;
    s.camera.azimuth = 30 + 50 * l, s.camera.elevation = 20 - 15 * l;
    rf_image *want = NULL, *img = NULL;
    assert_int_equal(rf_image_create(&want, 37, 29, 1), RF_OK);
    assert_int_equal(rf_image_create(&img, 37, 29, 1), RF_OK);
    s.workers = 1;
    assert_int_equal(rf_render_reference(&s, ref, want), RF_OK);
    assert_true(rft_coverage(want) > 5);
    for (int workers = 1; workers <= 3; workers += 2) {
      s.workers = workers;
      rf_renderer *rd = open_level("disk", path, l, 4, workers);
      rf_renderer *r1 = open_level("shm", path, l, 4, workers);
      rf_renderer *r2 = open_level("shm", path, l, 6, workers);
      for (int t = 0; t < RF_TRAVERSAL_COUNT; t++) {
        rf_worker_stats pw[3];
        s.traversal = (rf_traversal)t;
        assert_int_equal(rf_renderer_render(rd, &s, img, pw, err, sizeof err), RF_OK);
        assert_true(rft_same_image(img, want));
        if (t == RF_TRAVERSAL_RAYFRONT)
          for (int w = 0; w < workers; w++) assert_int_equal(pw[w].refetches, 0);
        assert_int_equal(rf_renderer_render(r1, &s, img, NULL, err, sizeof err), RF_OK);
        assert_true(rft_same_image(img, want));
        assert_int_equal(rf_renderer_render(r2, &s, img, NULL, err, sizeof err), RF_OK);
        assert_true(rft_same_image(img, want));
      }
      assert_int_equal(rf_renderer_grid(rd)->dims[0], rf_volume_get_info(ref)->dims[0]);
      rf_renderer_close(&rd);
      rf_renderer_close(&r1);
      rf_renderer_close(&r2);
    }
    rf_image_close(&want);
    rf_image_close(&img);
    rf_volume *next = down(ref);
    rf_volume_close(&ref);
    ref = next;
  }
  rf_volume_close(&ref);
  rf_tf_close(&tf);
  rf_volume_close(&v);
}

/* ---- --level=auto ------------------------------------------------------- */

static void auto_picks_the_coarsest_level_that_fits_a_pixel(void **state) {
  (void)state;
  /* 64^3 of spacing 1: levels of voxel 1, 2, 4, 8. */
  const double sp[4][3] = {{1, 1, 1}, {2, 2, 2}, {4, 4, 4}, {8, 8, 8}}, ext[3] = {64, 64, 64};
  const double diag = sqrt(3.0) * 64;
  rf_camera cam;
  rf_camera_default(&cam);
  /* Parallel, 256 wide: a pixel is diag / zoom / 256. */
  cam.zoom = diag / 256 / 2; /* the footprint is exactly 2: level 1 */
  assert_true(fabs(rf_pixel_footprint(&cam, ext, 256, 100) - 2) < 1e-12);
  assert_int_equal(rf_level_pick(&cam, ext, 256, 100, sp, 4), 1);
  cam.zoom *= 1.001; /* a little less than 2: level 0 */
  assert_int_equal(rf_level_pick(&cam, ext, 256, 100, sp, 4), 0);
  cam.zoom = diag / 256 / 7.9;
  assert_int_equal(rf_level_pick(&cam, ext, 256, 100, sp, 4), 2);
  cam.zoom = diag / 256 / 8; /* exactly 8 */
  assert_int_equal(rf_level_pick(&cam, ext, 100, 256, sp, 4), 3); /* the longer side counts */
  cam.zoom = 0.001; /* far away: the coarsest there is */
  assert_int_equal(rf_level_pick(&cam, ext, 256, 256, sp, 4), 3);
  assert_int_equal(rf_level_pick(&cam, ext, 256, 256, sp, 2), 1);
  cam.zoom = 10; /* close: level 0 */
  assert_int_equal(rf_level_pick(&cam, ext, 256, 256, sp, 4), 0);
  /* Perspective: at the centre's depth, dist = diag / 2 / sin(fov / 2), the
   * image height spans 2 dist tan(fov / 2) / zoom. */
  cam.projection = RF_PROJECTION_PERSPECTIVE;
  cam.fov = 40;
  double h = 0.5 * 40 * 3.14159265358979323846 / 180, dist = 0.5 * diag / sin(h);
  cam.zoom = 2 * dist * tan(h) / 200 / 4; /* height 200: a footprint of 4 */
  assert_true(fabs(rf_pixel_footprint(&cam, ext, 999, 200) - 4) < 1e-12);
  assert_int_equal(rf_level_pick(&cam, ext, 999, 200, sp, 4), 2); /* width does not count */
  cam.zoom *= 1.001;
  assert_int_equal(rf_level_pick(&cam, ext, 999, 200, sp, 4), 1);
  /* Anisotropic voxels: the largest spacing must fit. */
  const double an[2][3] = {{1, 1, 1}, {2, 2, 6}};
  cam.projection = RF_PROJECTION_PARALLEL;
  cam.zoom = diag / 256 / 5;
  assert_int_equal(rf_level_pick(&cam, ext, 256, 256, an, 2), 0);
  cam.zoom = diag / 256 / 6;
  assert_int_equal(rf_level_pick(&cam, ext, 256, 256, an, 2), 1);
}

/* ---- the tools ---------------------------------------------------------- */

static void run(const char *tool, const char *args, rft_outcome *r) {
  rft_exec(rft_tool(tool), args, rft_dir, r);
}

static void expect_line(const char *tool, const char *args, int rc, const char *line) {
  rft_outcome r;
  char want[2048];
  run(tool, args, &r);
  snprintf(want, sizeof want, "%s\n", line);
  if (r.rc != rc || strcmp(r.err, want) != 0)
    fail_msg("%s %s: exit %d '%s', want %d '%s'", tool, args, r.rc, r.err, rc, line);
}

/* The "level" of a stats file. */
static int stats_level(const char *name) {
  char buf[8192];
  rft_slurp(rft_path(name), buf, sizeof buf);
  const char *p = strstr(buf, "\"level\": ");
  assert_non_null(p);
  return atoi(p + 9);
}

static int same_files(const char *a, const char *b) {
  size_t na, nb;
  uint8_t *x = rft_read_file(rft_path(a), &na), *y = rft_read_file(rft_path(b), &nb);
  int same = x && y && na == nb && memcmp(x, y, na) == 0;
  free(x);
  free(y);
  return same;
}

/* rf-gen --levels writes, generated a few planes at a time, the same bytes as
 * rf-brick build --levels of rf-gen's NRRD of the same data set; --levels
 * without a store, or past the volume's depth, is refused with its line. */
static void rf_gen_writes_the_pyramid_rf_brick_builds(void **state) {
  (void)state;
  rft_outcome r;
  char line[2048];
  run("rf-gen", "spheres --size=40,36,30 -o D/s.nrrd", &r);
  assert_int_equal(r.rc, 0);
  const char *levels[] = {"auto", "2"};
  for (int i = 0; i < 2; i++) {
    char args[256];
    snprintf(args, sizeof args, "build D/s.nrrd -o D/b.rfb --cell=8 --levels=%s", levels[i]);
    run("rf-brick", args, &r);
    assert_int_equal(r.rc, 0);
    snprintf(args, sizeof args, "spheres --size=40,36,30 --cell=8 --levels=%s -o D/g.rfb", levels[i]);
    run("rf-gen", args, &r);
    assert_int_equal(r.rc, 0);
    assert_true(same_files("b.rfb", "g.rfb"));
    rf_store *d = NULL;
    rf_store_info si;
    char err[512];
    assert_int_equal(rf_store_open(&d, rft_path("g.rfb"), NULL, err, sizeof err), RF_OK);
    rf_store_get_info(d, &si);
    assert_int_equal(si.levels, i == 0 ? 4 : 2); /* auto: 40 -> 20 -> 10 -> 5, one cell of 8 */
    rf_store_close(&d);
  }
  snprintf(line, sizeof line, "rf-gen: --levels is for a brick store (-o OUT.rfb), not %s/x.nrrd", rft_dir);
  expect_line("rf-gen", "head --size=8 --levels=2 -o D/x.nrrd", 2, line);
  snprintf(line, sizeof line, "rf-gen: --cell is for a brick store (-o OUT.rfb), not %s/x.nrrd", rft_dir);
  expect_line("rf-gen", "head --size=8 --cell=8 -o D/x.nrrd", 2, line);
  expect_line("rf-gen", "head --size=8 --levels=x -o D/x.rfb", 2,
              "rf-gen: bad --levels (want auto or 1..32, level 0 included): x");
  expect_line("rf-gen", "head --size=8 --levels=33 -o D/x.rfb", 2,
              "rf-gen: bad --levels (want auto or 1..32, level 0 included): 33");
  snprintf(line, sizeof line,
           "rf-gen: %s/x.rfb: 9 levels asked for, but a 8x8x8 volume has at most 4 (down to one voxel)",
           rft_dir);
  expect_line("rf-gen", "head --size=8 --levels=9 -o D/x.rfb", 1, line);
  assert_int_equal(access(rft_path("x.rfb"), F_OK), -1);
}

static void tools_build_describe_render_and_refuse(void **state) {
  (void)state;
  rft_outcome r;
  char line[2048];
  run("rf-gen", "head --size=64 -o D/h.nrrd", &r);
  assert_int_equal(r.rc, 0);
  run("rf-brick", "build D/h.nrrd -o D/p.rfb --cell=8 --levels=auto --zstd-level=5", &r);
  assert_int_equal(r.rc, 0);
  run("rf-brick", "info D/p.rfb", &r);
  assert_int_equal(r.rc, 0);
  const char *lines[] = {"(8 x 8 x 8) of edge 8, 2 ghost voxels, zstd level 5",
                         "levels:      4 (level 0 above",
                         "  level 0    64 x 64 x 64, spacing 1 x 1 x 1, 512 cells (8 x 8 x 8), ",
                         "  level 1    32 x 32 x 32, spacing 2 x 2 x 2, 64 cells (4 x 4 x 4), ",
                         "  level 2    16 x 16 x 16, spacing 4 x 4 x 4, 8 cells (2 x 2 x 2), ",
                         "  level 3    8 x 8 x 8, spacing 8 x 8 x 8, 1 cell (1 x 1 x 1), "};
  for (size_t i = 0; i < sizeof lines / sizeof *lines; i++)
    if (!strstr(r.out, lines[i])) fail_msg("info lacks '%s':\n%s", lines[i], r.out);
  run("rf-brick", "verify D/p.rfb", &r);
  assert_int_equal(r.rc, 0);
  assert_non_null(strstr(r.out, "585 cells in 4 levels: all checksums hold"));

  /* A level renders the same through disk and shm, its stats name it; the
   * default step of level 1 (spacing 2) is 1, of level 0 0.5. */
  for (int l = 0; l < 4; l++) {
    char a[512];
    snprintf(a, sizeof a,
             "--provider=disk --volume=D/p.rfb --level=%d --size=48 --quiet --output=D/d.png "
             "--stats=D/d.json --workers=2", l);
    run("rf-render", a, &r);
    assert_int_equal(r.rc, 0);
    assert_int_equal(stats_level("d.json"), l);
    snprintf(a, sizeof a,
             "--provider=shm --volume=D/p.rfb --level=%d --cell=8 --size=48 --quiet "
             "--output=D/s.png --step=%g --workers=3", l, 0.5 * (1 << l));
    run("rf-render", a, &r);
    assert_int_equal(r.rc, 0);
    assert_true(same_files("d.png", "s.png"));
  }
  /* Under MPI (when the build has it and mpirun is here): each rank loads its
   * home cells of the level, and the image is disk's. */
  const char *mpirun = access("/usr/bin/mpirun", X_OK) == 0 ? "/usr/bin/mpirun" : NULL;
  if (mpirun && access(rft_tool("rf-render"), X_OK) == 0) {
    setenv("OMPI_ALLOW_RUN_AS_ROOT", "1", 1);
    setenv("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1", 1);
    setenv("OMPI_MCA_rmaps_base_oversubscribe", "1", 1);
    for (int l = 1; l < 4; l += 2) {
      char a[1024];
      snprintf(a, sizeof a,
               "--provider=disk --volume=D/p.rfb --level=%d --size=48 --quiet --output=D/d.png", l);
      run("rf-render", a, &r);
      assert_int_equal(r.rc, 0);
      snprintf(a, sizeof a,
               "--oversubscribe -np 2 %s --provider=mpi --volume=D/p.rfb --level=%d --cell=8 "
               "--size=48 --quiet --output=D/m.png --stats=D/m.json", rft_tool("rf-render"), l);
      /* Under LeakSanitizer, OpenMPI's own leaks are suppressed as in the mpi
       * suite (.ci/lsan-mpi.supp); ours still fail. */
      char supp[1200], lsan[1400];
      const char *src = getenv("RF_TESTS_SRC"), *old = getenv("LSAN_OPTIONS");
      char *saved = old ? strdup(old) : NULL;
      snprintf(supp, sizeof supp, "%s/../.ci/lsan-mpi.supp", src ? src : ".");
      if (access(supp, R_OK) == 0) {
        snprintf(lsan, sizeof lsan, "suppressions=%s:print_suppressions=0:fast_unwind_on_malloc=0",
                 supp);
        setenv("LSAN_OPTIONS", lsan, 1);
      }
      rft_exec(mpirun, a, rft_dir, &r);
      if (saved) setenv("LSAN_OPTIONS", saved, 1);
      else unsetenv("LSAN_OPTIONS");
      free(saved);
      if (r.rc != 0 && strstr(r.err, "this build has no MPI support")) break;
      if (r.rc != 0) fail_msg("mpirun: exit %d: %s", r.rc, r.err);
      assert_true(same_files("d.png", "m.png"));
      assert_int_equal(stats_level("m.json"), l);
    }
  }
  /* Level 0 of the store is the volume; for spacing 1 the default step is
   * 0.5, as it always was. */
  run("rf-render", "--provider=disk --volume=D/p.rfb --size=48 --quiet --output=D/a.png", &r);
  assert_int_equal(r.rc, 0);
  run("rf-render", "--provider=shm --volume=D/h.nrrd --cell=8 --size=48 --quiet --output=D/b.png", &r);
  assert_int_equal(r.rc, 0);
  assert_true(same_files("a.png", "b.png"));
  run("rf-render", "--provider=shm --volume=D/h.nrrd --size=48 --quiet --output=D/b.png --step=0.5", &r);
  assert_true(same_files("a.png", "b.png"));
  run("rf-render", "--provider=shm --volume=D/h.nrrd --size=48 --quiet --output=D/b.png --step=0.4", &r);
  assert_false(same_files("a.png", "b.png")); /* the step matters, so the above says something */

  /* auto: diag 64 sqrt(3) = 110.85 over 48 pixels is 2.31 per pixel at zoom
   * 1: level 1; at zoom 0.25, 9.2: level 3; zoom 4: level 0. */
  const struct {
    const char *view;
    int level;
  } autos[] = {{"--zoom=1", 1},
               {"--zoom=0.25", 3},
               {"--zoom=4", 0},
               {"--zoom=0.5773502691896258", 2}, /* 110.85 / 0.577 / 48 = 4 exactly */
               {"--projection=perspective --zoom=1", 1},
               {"--projection=perspective --zoom=0.2", 3}};
  for (size_t i = 0; i < sizeof autos / sizeof *autos; i++) {
    char a[512];
    snprintf(a, sizeof a,
             "--provider=disk --volume=D/p.rfb --level=auto %s --size=48 --quiet "
             "--output=D/auto.png --stats=D/auto.json", autos[i].view);
    run("rf-render", a, &r);
    assert_int_equal(r.rc, 0);
    if (stats_level("auto.json") != autos[i].level)
      fail_msg("%s: level %d, want %d", autos[i].view, stats_level("auto.json"), autos[i].level);
  }
  /* auto on a volume without levels renders level 0. */
  run("rf-render", "--volume=D/h.nrrd --level=auto --zoom=0.1 --size=48 --quiet --output=D/auto.png --stats=D/auto.json", &r);
  assert_int_equal(r.rc, 0);
  assert_int_equal(stats_level("auto.json"), 0);

  /* Refusals: one line each. */
  snprintf(line, sizeof line, "rf-render: --level=4: %s/p.rfb has 4 levels (0..3)", rft_dir);
  expect_line("rf-render", "--provider=disk --volume=D/p.rfb --level=4 --size=8 --quiet --output=D/n.png", 1, line);
  expect_line("rf-render", "--provider=shm --volume=D/p.rfb --level=4 --size=8 --quiet --output=D/n.png", 1, line);
  snprintf(line, sizeof line,
           "rf-render: --level=1: %s/h.nrrd has one resolution level (a brick store built with "
           "--levels, or an OME-Zarr multiscale, has more)", rft_dir);
  expect_line("rf-render", "--volume=D/h.nrrd --level=1 --size=8 --quiet --output=D/n.png", 1, line);
  expect_line("rf-render", "--volume=D/h.nrrd --level=x --size=8", 2,
              "rf-render: --level: 'x' is not 'auto' or an integer in [0, 64]");
  expect_line("rf-render", "--volume=D/h.nrrd --level=-1 --size=8", 2,
              "rf-render: --level: '-1' is not 'auto' or an integer in [0, 64]");
  const char *usage_bad[][2] = {
      {"build D/h.nrrd -o D/n.rfb --levels=0", "rf-brick: bad --levels '0': want auto or 1..32, level 0 included"},
      {"build D/h.nrrd -o D/n.rfb --levels=33", "rf-brick: bad --levels '33': want auto or 1..32, level 0 included"},
      {"build D/h.nrrd -o D/n.rfb --levels=two", "rf-brick: bad --levels 'two': want auto or 1..32, level 0 included"},
      {"build D/h.nrrd -o D/n.rfb --levels=", "rf-brick: bad --levels '': want auto or 1..32, level 0 included"},
      {"build D/h.nrrd -o D/n.rfb --input-level=1", "rf-brick: --input-level: the input's resolution level is now --level=N"},
      {"build D/h.nrrd -o D/n.rfb --zstd-level=99", "rf-brick: bad --zstd-level '99'"},
      {"build D/h.nrrd -o D/n.rfb --level=40", "rf-brick: bad --level '40': the input's resolution level, 0..31 (the zstd level is --zstd-level)"},
  };
  for (size_t i = 0; i < sizeof usage_bad / sizeof *usage_bad; i++) {
    run("rf-brick", usage_bad[i][0], &r);
    assert_int_equal(r.rc, 2);
    if (strncmp(r.err, usage_bad[i][1], strlen(usage_bad[i][1])) != 0 ||
        r.err[strlen(usage_bad[i][1])] != '\n')
      fail_msg("rf-brick %s: '%s', want '%s'", usage_bad[i][0], r.err, usage_bad[i][1]);
  }
  snprintf(line, sizeof line,
           "rf-brick: %s/n.rfb: 8 levels asked for, but a 64x64x64 volume has at most 7 (down to "
           "one voxel)", rft_dir);
  expect_line("rf-brick", "build D/h.nrrd -o D/n.rfb --levels=8", 1, line);
  snprintf(line, sizeof line,
           "rf-brick: --level=1: %s/h.nrrd has one resolution level (only brick stores and "
           "OME-Zarr multiscales have more; the zstd level is --zstd-level)", rft_dir);
  expect_line("rf-brick", "build D/h.nrrd -o D/n.rfb --level=1", 1, line);
  /* The old zstd spelling is not taken silently as a resolution level. */
  snprintf(line, sizeof line,
           "rf-brick: --level=19: %s/h.nrrd has one resolution level (only brick stores and "
           "OME-Zarr multiscales have more; the zstd level is --zstd-level)", rft_dir);
  expect_line("rf-brick", "build D/h.nrrd -o D/n.rfb --level=19", 1, line);
  snprintf(line, sizeof line, "rf-brick: %s/p.rfb: level 5 asked for, but the store has 4 levels (0..3)", rft_dir);
  expect_line("rf-brick", "build D/p.rfb -o D/n.rfb --level=5", 1, line);
  assert_int_equal(access(rft_path("n.rfb"), F_OK), -1);
  /* A store's level as the input of another store: its level 2 is a 16^3 volume. */
  run("rf-brick", "build D/p.rfb -o D/l2.rfb --level=2 --cell=4", &r);
  assert_int_equal(r.rc, 0);
  run("rf-brick", "info D/l2.rfb", &r);
  assert_non_null(strstr(r.out, "volume:      16 x 16 x 16 uint8, spacing 4 x 4 x 4"));

  /* A flipped byte in a coarse level's frame: verify names the level and cell. */
  rf_store *d = NULL;
  assert_int_equal(rf_store_open_level(&d, rft_path("p.rfb"), 2, NULL, NULL, 0), RF_OK);
  const rf__store_entry *e = rf__store_entry_at(d, 5);
  uint64_t at = e->offset + e->csize / 2, off = e->offset;
  rf_store_close(&d);
  size_t n;
  uint8_t *b = rft_read_file(rft_path("p.rfb"), &n);
  b[at] ^= 0x10;
  assert_int_equal(rft_write_file(rft_path("q.rfb"), b, n), 0);
  free(b);
  run("rf-brick", "verify D/q.rfb", &r);
  assert_int_equal(r.rc, 1);
  snprintf(line, sizeof line, "rf-brick: level 2: %s/q.rfb: cell 5 (offset %llu", rft_dir,
           (unsigned long long)off);
  if (strncmp(r.err, line, strlen(line)) != 0) fail_msg("verify: '%s', want '%s...'", r.err, line);
  assert_non_null(strstr(r.err, "q.rfb: 1 of 585 cells are bad\n"));
  /* Levels 0, 1 and 3 are sound and still render. */
  run("rf-render", "--provider=disk --volume=D/q.rfb --level=1 --size=16 --quiet --output=D/ok.png", &r);
  assert_int_equal(r.rc, 0);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(every_level_is_the_reference_downsample),
      cmocka_unit_test(integer_means_round_half_up),
      cmocka_unit_test(the_file_depends_only_on_the_planes),
      cmocka_unit_test(verify_filter_finds_a_wrong_mean),
      cmocka_unit_test(level_counts),
      cmocka_unit_test(bad_levels_are_refused),
      cmocka_unit_test(a_level_slice_is_the_level),
      cmocka_unit_test(version_1_still_opens_and_renders_the_same),
      cmocka_unit_test(a_level_renders_the_same_everywhere),
      cmocka_unit_test(auto_picks_the_coarsest_level_that_fits_a_pixel),
      cmocka_unit_test(tools_build_describe_render_and_refuse),
      cmocka_unit_test(rf_gen_writes_the_pyramid_rf_brick_builds),
  };
  return cmocka_run_group_tests(tests, rft_setup, rft_teardown);
}
