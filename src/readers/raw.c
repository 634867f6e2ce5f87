/* Raw volumes: bare voxels, x fastest, little-endian, no header. Everything
 * the file cannot say comes from the hints: dims and dtype are required,
 * spacing defaults to 1. The file's size must equal dims * voxel size
 * exactly, so a wrong guess at dims or type is caught rather than read. */
#include <string.h>

#include "readers/readers.h"
#include "rf_internal.h"

static int raw_probe(const char *path, const unsigned char *head, size_t n) {
  (void)path, (void)head, (void)n;
  return RF__PROBE_FALLBACK;
}

/* The volume shape from the hints, with a message for what is wrong. */
static rf_status raw_info(const char *path, const rf_read_hints *h, rf_volume_info *info,
                          char *errbuf, size_t errlen) {
  rf_status s;
  if (!h || !h->have_dims || !h->have_dtype)
    return rf__errf(errbuf, errlen, RF_EINVAL,
                    "%s: not a recognised format; reading it as raw needs dims and dtype", path);
  memcpy(info->dims, h->dims, sizeof info->dims);
  info->dtype = h->dtype;
  for (int a = 0; a < 3; a++) {
    info->spacing[a] = h->have_spacing ? h->spacing[a] : 1.0;
    if (!rf__spacing_ok(info->spacing[a]))
      return rf__spacing_error(errbuf, errlen, path, NULL, info->spacing[a]);
  }
  s = rf_volume_info_check(info);
  if (s == RF_EDTYPE)
    return rf__errf(errbuf, errlen, s, "%s: unknown dtype %d", path, (int)h->dtype);
  if (s == RF_EOVERFLOW) return rf__errf(errbuf, errlen, s, "%s: dims overflow", path);
  if (s != RF_OK)
    return rf__errf(errbuf, errlen, s, "%s: dims must be >= 1", path);
  return RF_OK;
}

/* The file's bytes from f's position must be exactly the volume's: *want. */
static rf_status raw_check_size(FILE *f, const char *path, const rf_volume_info *info,
                                size_t *want, char *errbuf, size_t errlen) {
  long long have;
  *want = (size_t)info->dims[0] * (size_t)info->dims[1] * (size_t)info->dims[2] *
          rf_dtype_size(info->dtype);
  if ((have = rf__bytes_left(f)) < 0)
    return rf__errf(errbuf, errlen, RF_EIO, "%s: cannot tell the file's size", path);
  if ((unsigned long long)have != (unsigned long long)*want)
    return rf__errf(errbuf, errlen, (unsigned long long)have < *want ? RF_ETRUNC : RF_EFORMAT,
                    "%s: file is %lld bytes, but %lldx%lldx%lld %s needs %zu", path, have,
                    (long long)info->dims[0], (long long)info->dims[1], (long long)info->dims[2],
                    rf_dtype_name(info->dtype), *want);
  return RF_OK;
}

static rf_status raw_read(FILE *f, const char *path, const rf_read_hints *hints, rf_volume **out,
                          char *errbuf, size_t errlen) {
  rf_volume_info info;
  rf_volume *v = NULL;
  rf_status s;
  size_t want, w;
  if ((s = raw_info(path, hints, &info, errbuf, errlen)) != RF_OK) return s;
  if ((s = raw_check_size(f, path, &info, &want, errbuf, errlen)) != RF_OK) return s;
  w = rf_dtype_size(info.dtype);
  if ((s = rf_volume_create(&v, &info)) != RF_OK)
    return rf__errf(errbuf, errlen, s, "%s: cannot allocate %zu bytes", path, want);
  if ((s = rf__read_exact(f, rf_volume_data(v), want, NULL)) != RF_OK) {
    s = rf__errf(errbuf, errlen, s, "%s: %s", path,
                 s == RF_EIO ? "read error" : "file is truncated");
    goto fail;
  }
  if (w > 1 && !rf__host_little()) rf__swap_bytes(rf_volume_data(v), want / w, w);
  *out = v;
  return RF_OK;
fail:
  rf_volume_close(&v);
  return s;
}

/* The stored type of a raw dtype (raw files hold the volume's own type). */
static rf__stype raw_stype(rf_dtype t) {
  switch (t) {
    case RF_DTYPE_UINT8: return RF__ST_U8;
    case RF_DTYPE_UINT16: return RF__ST_U16;
    case RF_DTYPE_INT16: return RF__ST_S16;
    case RF_DTYPE_FLOAT32: return RF__ST_F32;
  }
  return RF__ST_U8;
}

/* The same checks as raw_read; then the file itself is the stream. */
static rf_status raw_open_stream(FILE *f, const char *path, const rf_read_hints *hints,
                                 rf__slabsrc *src, char *errbuf, size_t errlen) {
  rf_status s;
  size_t want;
  if ((s = raw_info(path, hints, &src->info, errbuf, errlen)) != RF_OK) return s;
  if ((s = raw_check_size(f, path, &src->info, &want, errbuf, errlen)) != RF_OK) return s;
  src->layout.type = raw_stype(src->info.dtype);
  src->layout.big_endian = 0;
  if ((s = rf__stream_init(&src->st, f, NULL, path, errbuf, errlen)) != RF_OK) return s;
  src->have_stream = 1;
  return RF_OK;
}

const rf__reader rf__reader_raw = {"raw", raw_probe, raw_read, raw_open_stream};
