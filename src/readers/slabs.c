/* rf_volume_slabs: a file's voxels handed out plane by plane. The reader the
 * table picks parses the header with its open_stream method, which leaves
 * a stream at the first voxel; each read decodes the next planes with the
 * same code rf_volume_read uses (rf__decode_voxels), so values match it byte
 * for byte. A reader without open_stream, or a format it cannot stream
 * (ascii NRRD), gives a whole volume that is sliced instead.
 *
 * Invariant: next_z planes have been delivered; after an error, failed is
 * set and only close is allowed (the stream position is unknown).
 */
#include <errno.h>
#include <stdlib.h>
#include <string.h>

#include "readers/readers.h"
#include "rf_internal.h"

struct rf_volume_slabs {
  char *path; /* the streams' messages point at it */
  FILE *f;    /* the file named path */
  rf__slabsrc src;
  int64_t next_z;
  int failed;
};

void rf__slabsrc_close(rf__slabsrc *src) {
  if (src->have_stream) rf__stream_close(&src->st);
  src->have_stream = 0;
  if (src->data) fclose(src->data);
  src->data = NULL;
  rf_volume_close(&src->whole);
  if (src->own_close) src->own_close(src->own);
  src->own = NULL, src->own_read = NULL, src->own_close = NULL;
}

rf_status rf__volume_alloc(rf_volume **out, const rf_volume_info *info, const char *path,
                           char *errbuf, size_t errlen) {
  rf_status s = rf_volume_create(out, info);
  if (s != RF_OK)
    return rf__errf(errbuf, errlen, s, "%s: cannot allocate the %lldx%lldx%lld volume", path,
                    (long long)info->dims[0], (long long)info->dims[1], (long long)info->dims[2]);
  return RF_OK;
}

rf_status rf__read_streamed(rf__open_stream_fn open_stream, FILE *f, const char *path,
                            const rf_read_hints *hints, rf_volume **out, char *errbuf,
                            size_t errlen) {
  rf__slabsrc src;
  rf_volume *v = NULL;
  rf_status s;
  memset(&src, 0, sizeof src);
  if ((s = open_stream(f, path, hints, &src, errbuf, errlen)) != RF_OK) return s;
  if (src.whole) {
    v = src.whole;
    src.whole = NULL;
  } else if ((s = rf__volume_alloc(&v, &src.info, path, errbuf, errlen)) == RF_OK &&
             (s = rf__read_voxels(&src.st, &src.layout, v)) == RF_OK && src.check_end) {
    s = rf__stream_end(&src.st);
  }
  rf__slabsrc_close(&src);
  if (s == RF_OK) *out = v;
  else rf_volume_close(&v);
  return s;
}

/* Fallback: the whole volume through the reader's read. */
static rf_status open_whole(const rf__reader *r, rf_volume_slabs *s, const rf_read_hints *hints,
                            char *errbuf, size_t errlen) {
  rf_status st = r->read(s->f, s->path, hints, &s->src.whole, errbuf, errlen);
  if (st != RF_OK) {
    rf_volume_close(&s->src.whole);
    return st;
  }
  s->src.info = *rf_volume_get_info(s->src.whole);
  return RF_OK;
}

static rf_status open_source(rf_volume_slabs *s, const rf_read_hints *hints, char *errbuf,
                             size_t errlen) {
  const rf__reader *r = rf__choose_reader(s->f, s->path);
  if (!r) return rf__errf(errbuf, errlen, RF_EFORMAT, "%s: unrecognised file format", s->path);
  if (fseeko(s->f, 0, SEEK_SET) != 0)
    return rf__errf(errbuf, errlen, RF_EIO, "%s: cannot seek: %s", s->path, strerror(errno));
  if (!r->open_stream) return open_whole(r, s, hints, errbuf, errlen);
  rf_status st = r->open_stream(s->f, s->path, hints, &s->src, errbuf, errlen);
  if (st == RF_OK && s->src.whole) s->src.info = *rf_volume_get_info(s->src.whole);
  return st;
}

rf_status rf_volume_slabs_open(const char *path, const rf_read_hints *hints,
                               rf_volume_slabs **out, char *errbuf, size_t errlen) {
  rf_volume_slabs *s = NULL;
  rf_status st;
  if (errbuf && errlen) errbuf[0] = '\0';
  if (out) *out = NULL;
  if (!path || !out)
    return rf__errf(errbuf, errlen, RF_EINVAL, "rf_volume_slabs_open: no path or out");
  if (!(s = calloc(1, sizeof *s)) || !(s->path = malloc(strlen(path) + 1))) {
    st = rf__errf(errbuf, errlen, RF_ENOMEM, "%s: out of memory", path);
    goto fail;
  }
  memcpy(s->path, path, strlen(path) + 1);
  int claimed = 0;
  if ((st = rf__path_open(path, hints, &s->src, &claimed, errbuf, errlen)) != RF_OK) goto fail;
  if (!claimed && (st = rf__open_regular(path, path, &s->f, errbuf, errlen)) != RF_OK) goto fail;
  if (!claimed && (st = open_source(s, hints, errbuf, errlen)) != RF_OK) goto fail;
  *out = s;
  return RF_OK;
fail:
  rf_volume_slabs_close(&s);
  return st;
}

const rf_volume_info *rf_volume_slabs_info(const rf_volume_slabs *s) {
  return s ? &s->src.info : NULL;
}

int64_t rf_volume_slabs_next_z(const rf_volume_slabs *s) { return s ? s->next_z : 0; }

/* Decode the planes from the stream; after the last, end a compressed one. */
static rf_status read_stream(rf_volume_slabs *s, int64_t nz, void *planes, char *errbuf,
                             size_t errlen) {
  const rf_volume_info *in = &s->src.info;
  size_t plane = (size_t)in->dims[0] * (size_t)in->dims[1];
  rf_status st;
  s->src.st.errbuf = errbuf, s->src.st.errlen = errlen;
  st = rf__decode_voxels(&s->src.st, &s->src.layout, in->dtype, planes, plane * (size_t)nz,
                         plane * (size_t)s->next_z, plane * (size_t)in->dims[2]);
  if (st == RF_OK && s->next_z + nz == in->dims[2] && s->src.check_end)
    st = rf__stream_end(&s->src.st);
  return st;
}

rf_status rf_volume_slabs_read(rf_volume_slabs *s, int64_t nz, void *planes, char *errbuf,
                               size_t errlen) {
  rf_status st;
  size_t plane_bytes;
  if (errbuf && errlen) errbuf[0] = '\0';
  if (!s || !planes || s->failed || nz < 1 || nz > s->src.info.dims[2] - s->next_z)
    return rf__errf(errbuf, errlen, RF_EINVAL, "rf_volume_slabs_read: bad arguments or state");
  plane_bytes = (size_t)s->src.info.dims[0] * (size_t)s->src.info.dims[1] *
                rf_dtype_size(s->src.info.dtype);
  if (s->src.own_read) {
    st = s->src.own_read(s->src.own, s->next_z, nz, planes, errbuf, errlen);
  } else if (s->src.whole) {
    memcpy(planes, (const unsigned char *)rf_volume_cdata(s->src.whole) +
                       plane_bytes * (size_t)s->next_z,
           plane_bytes * (size_t)nz);
    st = RF_OK;
  } else {
    st = read_stream(s, nz, planes, errbuf, errlen);
  }
  if (st != RF_OK) s->failed = 1;
  else s->next_z += nz;
  return st;
}

void rf_volume_slabs_close(rf_volume_slabs **s) {
  if (!s || !*s) return;
  rf__slabsrc_close(&(*s)->src);
  if ((*s)->f) fclose((*s)->f);
  free((*s)->path);
  free(*s);
  *s = NULL;
}
