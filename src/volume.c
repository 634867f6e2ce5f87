/* Volumes in memory: voxel types, the validity rules of rf_volume_info, the
 * rf_volume object (one zero-initialised block, x fastest) and its accessors,
 * and the NRRD writer.
 *
 * Invariant: an rf_volume's info always passes rf_volume_info_check, so its
 * byte count fits in size_t and below 2^62. The writer emits an attached
 * raw little-endian NRRD through rf__out_*: a failed write leaves nothing
 * at the target path. The readers live in src/readers/.
 */
#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "readers/readers.h"
#include "rf_internal.h"

struct rf_volume {
  rf_volume_info info;
  size_t bytes;
  void *data;
};

static const struct {
  rf_dtype type;
  size_t size;
  const char *name;  /* canonical */
  const char *alias; /* accepted by rf_dtype_parse */
  const char *nrrd;  /* what the NRRD writer calls it */
} dtypes[] = {
    {RF_DTYPE_UINT8, 1, "uint8", "uchar", "uint8"},
    {RF_DTYPE_UINT16, 2, "uint16", "ushort", "uint16"},
    {RF_DTYPE_INT16, 2, "int16", "short", "int16"},
    {RF_DTYPE_FLOAT32, 4, "float32", "float", "float"},
};
#define N_DTYPES (sizeof dtypes / sizeof dtypes[0])

static int dtype_index(rf_dtype t) {
  for (size_t i = 0; i < N_DTYPES; i++)
    if (dtypes[i].type == t) return (int)i;
  return -1;
}

size_t rf_dtype_size(rf_dtype t) {
  int i = dtype_index(t);
  return i < 0 ? 0 : dtypes[i].size;
}

const char *rf_dtype_name(rf_dtype t) {
  int i = dtype_index(t);
  return i < 0 ? NULL : dtypes[i].name;
}

rf_status rf_dtype_parse(const char *name, rf_dtype *out) {
  if (!name || !out) return RF_EINVAL;
  for (size_t i = 0; i < N_DTYPES; i++) {
    if (strcmp(name, dtypes[i].name) == 0 || strcmp(name, dtypes[i].alias) == 0) {
      *out = dtypes[i].type;
      return RF_OK;
    }
  }
  return RF_EDTYPE;
}

/* Voxel bytes of a checked info's shape, or RF_EOVERFLOW. */
static rf_status info_bytes(const rf_volume_info *info, size_t *bytes) {
  const uint64_t limit = (uint64_t)1 << 62;
  uint64_t n = rf_dtype_size(info->dtype);
  for (int a = 0; a < 3; a++) {
    uint64_t d = (uint64_t)info->dims[a];
    if (d > limit / n) return RF_EOVERFLOW;
    n *= d;
  }
  if (n > SIZE_MAX) return RF_EOVERFLOW;
  *bytes = (size_t)n;
  return RF_OK;
}

rf_status rf_volume_info_check(const rf_volume_info *info) {
  size_t bytes;
  if (!info) return RF_EINVAL;
  if (dtype_index(info->dtype) < 0) return RF_EDTYPE;
  for (int a = 0; a < 3; a++)
    if (info->dims[a] < 1) return RF_ERANGE;
  if (info_bytes(info, &bytes) != RF_OK) return RF_EOVERFLOW;
  for (int a = 0; a < 3; a++)
    if (!(info->spacing[a] >= RF_SPACING_MIN && info->spacing[a] <= RF_SPACING_MAX))
      return RF_ERANGE; /* NaN fails too */
  return RF_OK;
}

rf_status rf_volume_create(rf_volume **out, const rf_volume_info *info) {
  rf_volume *v = NULL;
  rf_status s;
  if (!out) return RF_EINVAL;
  *out = NULL;
  if ((s = rf_volume_info_check(info)) != RF_OK) return s;
  if (!(v = rf__calloc(1, sizeof *v))) goto fail;
  v->info = *info;
  if (info_bytes(info, &v->bytes) != RF_OK) goto fail;
  if (!(v->data = rf__calloc(1, v->bytes))) goto fail;
  *out = v;
  return RF_OK;
fail:
  free(v);
  return RF_ENOMEM;
}

void rf_volume_close(rf_volume **v) {
  if (!v || !*v) return;
  free((*v)->data);
  free(*v);
  *v = NULL;
}

const rf_volume_info *rf_volume_get_info(const rf_volume *v) { return v ? &v->info : NULL; }
void *rf_volume_data(rf_volume *v) { return v ? v->data : NULL; }
const void *rf_volume_cdata(const rf_volume *v) { return v ? v->data : NULL; }
size_t rf__volume_bytes(const rf_volume *v) { return v ? v->bytes : 0; }

/* Value of voxel number idx (linear, x fastest). */
static double value_at(const rf_volume *v, size_t idx) {
  switch (v->info.dtype) {
    case RF_DTYPE_UINT8: return ((const uint8_t *)v->data)[idx];
    case RF_DTYPE_UINT16: return ((const uint16_t *)v->data)[idx];
    case RF_DTYPE_INT16: return ((const int16_t *)v->data)[idx];
    case RF_DTYPE_FLOAT32: return ((const float *)v->data)[idx];
  }
  return 0;
}

void rf_volume_minmax(const rf_volume *v, double *lo, double *hi) {
  double mn = INFINITY, mx = -INFINITY;
  size_t n = v ? v->bytes / rf_dtype_size(v->info.dtype) : 0;
  for (size_t i = 0; i < n; i++) {
    double x = value_at(v, i);
    if (x < mn) mn = x; /* NaN compares false both ways: ignored */
    if (x > mx) mx = x;
  }
  if (mn > mx) mn = mx = 0;
  if (lo) *lo = mn;
  if (hi) *hi = mx;
}

static int64_t clamp_index(int64_t i, int64_t n) { return i < 0 ? 0 : i >= n ? n - 1 : i; }

double rf_volume_value(const rf_volume *v, int64_t i, int64_t j, int64_t k) {
  if (!v) return 0;
  const int64_t *d = v->info.dims;
  i = clamp_index(i, d[0]);
  j = clamp_index(j, d[1]);
  k = clamp_index(k, d[2]);
  return value_at(v, (size_t)i + (size_t)d[0] * ((size_t)j + (size_t)d[1] * (size_t)k));
}

void rf_read_hints_default(rf_read_hints *h) {
  if (!h) return;
  memset(h, 0, sizeof *h);
  h->dtype = RF_DTYPE_UINT8;
  for (int a = 0; a < 3; a++) h->dims[a] = 1, h->spacing[a] = 1.0;
}

static int write_header(FILE *f, const rf_volume_info *in) {
  const char *type = dtypes[dtype_index(in->dtype)].nrrd;
  int n = fprintf(f,
                  "NRRD0004\n# written by RayFront\ntype: %s\ndimension: 3\n"
                  "sizes: %lld %lld %lld\nspacings: %.17g %.17g %.17g\n"
                  "centers: cell cell cell\n%sencoding: raw\n\n",
                  type, (long long)in->dims[0], (long long)in->dims[1], (long long)in->dims[2],
                  in->spacing[0], in->spacing[1], in->spacing[2],
                  rf_dtype_size(in->dtype) > 1 ? "endian: little\n" : "");
  return n < 0 ? -1 : 0;
}

/* Write the voxels little-endian: as they are on a little-endian host,
 * through a swapped copy in chunks elsewhere. */
static int write_voxels(FILE *f, const rf_volume *v) {
  size_t w = rf_dtype_size(v->info.dtype);
  if (w == 1 || rf__host_little()) return fwrite(v->data, 1, v->bytes, f) == v->bytes ? 0 : -1;
  unsigned char buf[4096]; /* a multiple of every voxel size */
  for (size_t off = 0; off < v->bytes; off += sizeof buf) {
    size_t n = v->bytes - off < sizeof buf ? v->bytes - off : sizeof buf;
    memcpy(buf, (const unsigned char *)v->data + off, n);
    rf__swap_bytes(buf, n / w, w);
    if (fwrite(buf, 1, n, f) != n) return -1;
  }
  return 0;
}

rf_status rf_volume_write_nrrd(const rf_volume *v, const char *path, char *errbuf, size_t errlen) {
  rf__out o;
  rf_status s;
  if (!v || !path) return rf__errf(errbuf, errlen, RF_EINVAL, "write_nrrd: no volume or path");
  if ((s = rf__out_open(&o, path, errbuf, errlen)) != RF_OK) return s;
  if (write_header(o.f, &v->info) != 0 || write_voxels(o.f, v) != 0) {
    s = rf__errf(errbuf, errlen, RF_EWRITE, "%s: write failed: %s", path, strerror(errno));
    rf__out_abort(&o);
    return s;
  }
  return rf__out_commit(&o, path, errbuf, errlen);
}
