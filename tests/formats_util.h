/* Helpers shared by the format tests (NIfTI, MetaImage, NRRD ascii, the
 * render check): encoding values in any stored type and byte order, the
 * raw reference read, and voxel-by-voxel volume comparison; the scratch
 * directory, file writes and checked reads come from rf_test_util.h.
 * Header-only; each test includes it once. */
#ifndef RF_FORMATS_UTIL_H
#define RF_FORMATS_UTIL_H

#define _GNU_SOURCE
#include <float.h>
#include <ftw.h>
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>
#include <zlib.h>

#include <cmocka.h>

#include "rayfront/rayfront.h"
#include "readers/readers.h"
#include "slabs_check.h"

#define RFT_TAG "formats"
#include "rf_test_util.h"

/* Write through zlib's gz API (a gzip file, as nibabel writes .nii.gz). */
static inline void fu_write_gz(const char *path, const void *a, size_t na, const void *b, size_t nb) {
  gzFile g = gzopen(path, "wb6");
  assert_non_null(g);
  if (na) assert_int_equal(gzwrite(g, a, (unsigned)na), (int)na);
  if (nb) assert_int_equal(gzwrite(g, b, (unsigned)nb), (int)nb);
  assert_int_equal(gzclose(g), Z_OK);
}

/* zlib-compress (MetaImage's CompressedData). *out is malloc'ed. */
static inline unsigned char *fu_zlib(const void *src, size_t n, size_t *out_n) {
  uLongf cap = compressBound((uLong)n);
  unsigned char *dst = malloc(cap);
  assert_non_null(dst);
  assert_int_equal(compress2(dst, &cap, src, (uLong)n, 6), Z_OK);
  *out_n = cap;
  return dst;
}

/* Store x as type t, byte order big, at p. */
static inline void fu_put(unsigned char *p, rf__stype t, double x, int big) {
  size_t w = rf__stype_size(t);
  union {
    uint8_t u8; int8_t s8; uint16_t u16; int16_t s16; uint32_t u32; int32_t s32; float f; double d;
    unsigned char b[8];
  } u;
  switch (t) {
    case RF__ST_U8: u.u8 = (uint8_t)x; break;
    case RF__ST_S8: u.s8 = (int8_t)x; break;
    case RF__ST_U16: u.u16 = (uint16_t)x; break;
    case RF__ST_S16: u.s16 = (int16_t)x; break;
    case RF__ST_U32: u.u32 = (uint32_t)x; break;
    case RF__ST_S32: u.s32 = (int32_t)x; break;
    case RF__ST_F32: u.f = (float)x; break;
    case RF__ST_F64: u.d = x; break;
  }
  if (w > 1 && big == rf__host_little()) rf__swap_bytes(u.b, 1, w);
  memcpy(p, u.b, w);
}

/* n values spanning type t's range (deterministic). */
static inline void fu_values(rf__stype t, size_t n, double *v) {
  static const double lo[] = {0, 0, -128, 0, -32768, 0, -2147483648.0, -3e38, -1e300};
  static const double hi[] = {0, 255, 127, 65535, 32767, 4294967295.0, 2147483647.0, 3e38, 1e300};
  uint64_t h = 88172645463325252ull;
  for (size_t i = 0; i < n; i++) {
    h ^= h << 13, h ^= h >> 7, h ^= h << 17;
    double u = (double)(h >> 11) / 9007199254740992.0;
    if (t == RF__ST_F32 || t == RF__ST_F64) v[i] = (u - 0.5) * 2000.0 + (double)i / 7.0;
    else v[i] = floor(lo[t] + u * (hi[t] - lo[t] + 1));
    if (i == 0) v[i] = t == RF__ST_F64 ? 1.0 / 3.0 : lo[t]; /* the ends of the range */
    if (i == 1) v[i] = t == RF__ST_F64 ? -2e38 : hi[t];
  }
}

/* Encode n values as type t into a new buffer. */
static inline unsigned char *fu_encode(rf__stype t, const double *v, size_t n, int big) {
  size_t w = rf__stype_size(t);
  unsigned char *b = malloc(n * w + 1);
  assert_non_null(b);
  for (size_t i = 0; i < n; i++) fu_put(b + i * w, t, v[i], big);
  return b;
}

/* The RayFront type a stored type becomes, unscaled. */
static inline rf_dtype fu_dtype(rf__stype t) {
  rf__layout l = {t, 0, 0, 0, 0};
  return rf__layout_dtype(&l);
}

static inline rf__stype fu_stype(rf_dtype d) {
  switch (d) {
    case RF_DTYPE_UINT8: return RF__ST_U8;
    case RF_DTYPE_UINT16: return RF__ST_U16;
    case RF_DTYPE_INT16: return RF__ST_S16;
    case RF_DTYPE_FLOAT32: return RF__ST_F32;
  }
  return RF__ST_U8;
}

/* The same voxels given raw: values v (already what the volume should hold)
 * written as a little-endian raw file of type d, read with hints. */
static inline rf_volume *fu_raw_ref(const int64_t dims[3], const double sp[3], rf_dtype d,
                             const double *v) {
  size_t n = (size_t)(dims[0] * dims[1] * dims[2]);
  unsigned char *b = fu_encode(fu_stype(d), v, n, 0);
  rf_read_hints h;
  rf_read_hints_default(&h);
  h.have_dims = h.have_dtype = h.have_spacing = 1;
  memcpy(h.dims, dims, sizeof h.dims);
  memcpy(h.spacing, sp, sizeof h.spacing);
  h.dtype = d;
  const char *p = rft_path("ref.raw");
  rft_write(p, b, n * rf_dtype_size(d), NULL, 0);
  free(b);
  rf_volume *r = NULL;
  char err[256] = "";
  assert_int_equal(rf_volume_read(p, &h, &r, err, sizeof err), RF_OK);
  return r;
}

/* Same shape, spacing, type and every voxel value. */
static inline void fu_same_volume(const rf_volume *a, const rf_volume *b) {
  const rf_volume_info *x = rf_volume_get_info(a), *y = rf_volume_get_info(b);
  assert_int_equal(x->dtype, y->dtype);
  for (int i = 0; i < 3; i++) {
    assert_int_equal(x->dims[i], y->dims[i]);
    assert_true(x->spacing[i] == y->spacing[i]);
  }
  for (int64_t k = 0; k < x->dims[2]; k++)
    for (int64_t j = 0; j < x->dims[1]; j++)
      for (int64_t i = 0; i < x->dims[0]; i++) {
        double p = rf_volume_value(a, i, j, k), q = rf_volume_value(b, i, j, k);
        if (memcmp(&p, &q, sizeof p) != 0)
          print_error("voxel %lld,%lld,%lld: %.17g != %.17g\n", (long long)i, (long long)j,
                      (long long)k, p, q);
        assert_memory_equal(&p, &q, sizeof p);
      }
}

/* Every prefix (step `stride`) and `rounds` random mutations of file[0, n)
 * written to name are read or refused cleanly; gz writes through gzip. */
static inline void fu_mutations(const char *name, const unsigned char *file, size_t n, size_t stride,
                         int rounds) {
  unsigned char *mut = malloc(n);
  const char *p = rft_path(name);
  uint64_t seed = 987654321;
  assert_non_null(mut);
  for (size_t len = 0; len < n; len += stride) {
    rft_write(p, file, len, NULL, 0);
    rft_read_any(p, 1);
  }
  for (int r = 0; r < rounds; r++) {
    memcpy(mut, file, n);
    for (int k = 0; k < 1 + r % 4; k++) {
      seed = seed * 6364136223846793005ull + 1442695040888963407ull;
      mut[(seed >> 33) % n] = (unsigned char)(seed >> 20);
    }
    rft_write(p, mut, n, NULL, 0);
    rft_read_any(p, 1);
  }
  free(mut);
}

#endif
