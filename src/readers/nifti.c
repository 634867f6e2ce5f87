/* NIfTI-1 reader: single files (.nii, magic "n+1") and header/image pairs
 * (.hdr + .img, magic "ni1"), either gzip-compressed (.nii.gz); both byte
 * orders (told by sizeof_hdr); uint8, int8, uint16, int16, int32, uint32,
 * float32 and float64 (int8, int32, uint32 and float64 become float32); 1- to
 * 7-D files give their first 3-D volume; spacing from pixdim[1..3];
 * scl_slope/scl_inter applied (the volume becomes float32) unless the slope
 * is 0 or NaN (no scaling) or the pair is (1, 0). Orientation (qform, sform)
 * and units are not applied: voxels stay in file order, as a raw read would.
 * Every header field is checked before anything is allocated, and the data
 * size against the file's size. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "readers/readers.h"
#include "rf_internal.h"

#define HDR_SIZE 348

typedef struct nifti_ctx {
  const char *path;
  char *errbuf;
  size_t errlen;
  int swap, pair;
  unsigned char h[HDR_SIZE];
  int64_t dim[8];
  double vox_offset;
  rf__layout layout;
} nifti_ctx;

#define ERR(c, s, ...) rf__errf((c)->errbuf, (c)->errlen, (s), __VA_ARGS__)

static const struct {
  int code;
  rf__stype type; /* 0: a NIfTI type RayFront does not read */
  int bits;
  const char *name;
} nifti_types[] = {
    {2, RF__ST_U8, 8, "uint8"},        {4, RF__ST_S16, 16, "int16"},
    {8, RF__ST_S32, 32, "int32"},      {16, RF__ST_F32, 32, "float32"},
    {64, RF__ST_F64, 64, "float64"},   {256, RF__ST_S8, 8, "int8"},
    {512, RF__ST_U16, 16, "uint16"},   {768, RF__ST_U32, 32, "uint32"},
    {1, 0, 1, "binary"},               {32, 0, 64, "complex64"},
    {128, 0, 24, "rgb24"},             {1024, 0, 64, "int64"},
    {1280, 0, 64, "uint64"},           {1536, 0, 128, "float128"},
    {1792, 0, 128, "complex128"},      {2048, 0, 256, "complex256"},
    {2304, 0, 32, "rgba32"},
};

/* ---- header fields ------------------------------------------------------- */

/* The width-byte header field at off (2 or 4 bytes) into v, in host order. */
static void get_field(const nifti_ctx *c, size_t off, void *v, size_t width) {
  unsigned char b[4];
  memcpy(b, c->h + off, width);
  if (c->swap) rf__swap_bytes(b, 1, width);
  memcpy(v, b, width);
}

static uint32_t get_u32(const nifti_ctx *c, size_t off) {
  uint32_t v;
  get_field(c, off, &v, sizeof v);
  return v;
}

static int get_i16(const nifti_ctx *c, size_t off) {
  int16_t v;
  get_field(c, off, &v, sizeof v);
  return v;
}

static double get_f32(const nifti_ctx *c, size_t off) {
  uint32_t u = get_u32(c, off);
  float f;
  memcpy(&f, &u, 4);
  return f;
}

/* sizeof_hdr says the byte order; the magic whether data follows the header. */
static rf_status check_ident(nifti_ctx *c) {
  uint32_t n;
  memcpy(&n, c->h, 4);
  if (n == 540 || n == 0x1c020000u)
    return ERR(c, RF_EVERSION, "%s: sizeof_hdr 540: NIfTI-2 is not supported (only NIfTI-1)",
               c->path);
  if (n != HDR_SIZE && n != 0x5c010000u)
    return ERR(c, RF_EFORMAT, "%s: sizeof_hdr is not 348 in either byte order: not NIfTI-1",
               c->path);
  c->swap = n != HDR_SIZE;
  if (memcmp(c->h + 344, "n+1", 4) == 0) c->pair = 0;
  else if (memcmp(c->h + 344, "ni1", 4) == 0) c->pair = 1;
  else
    return ERR(c, RF_EFORMAT,
               "%s: magic is not \"n+1\" or \"ni1\" (ANALYZE 7.5 files are not supported)",
               c->path);
  return RF_OK;
}

static rf_status check_dims(nifti_ctx *c) {
  int nd = get_i16(c, 40);
  if (nd < 1 || nd > 7) return ERR(c, RF_EFORMAT, "%s: dim[0] is %d, want 1 to 7", c->path, nd);
  for (int i = 1; i <= 7; i++) {
    int d = get_i16(c, 40 + 2 * (size_t)i);
    if (i <= nd && d < 1)
      return ERR(c, RF_ERANGE, "%s: dim[%d] is %d, want >= 1", c->path, i, d);
    c->dim[i] = i <= nd ? d : 1;
  }
  c->dim[0] = nd;
  return RF_OK;
}

static rf_status check_type(nifti_ctx *c) {
  int code = get_i16(c, 70), bits = get_i16(c, 72);
  for (size_t i = 0; i < sizeof nifti_types / sizeof nifti_types[0]; i++) {
    if (nifti_types[i].code != code) continue;
    if (!nifti_types[i].type)
      return ERR(c, RF_EDTYPE, "%s: datatype %d (%s) is not supported (want a scalar integer "
                 "of up to 32 bits, float32 or float64)", c->path, code, nifti_types[i].name);
    if (bits != nifti_types[i].bits)
      return ERR(c, RF_EFORMAT, "%s: bitpix is %d, but datatype %d (%s) has %d", c->path, bits,
                 code, nifti_types[i].name, nifti_types[i].bits);
    c->layout.type = nifti_types[i].type;
    return RF_OK;
  }
  return ERR(c, RF_EDTYPE, "%s: datatype %d is not a NIfTI-1 type", c->path, code);
}

/* slope 0 or NaN: no scaling (the NIfTI rule); (1, 0): none needed. */
static rf_status check_scaling(nifti_ctx *c) {
  double slope = get_f32(c, 112), inter = get_f32(c, 116);
  if (slope == 0 || isnan(slope) || (slope == 1 && inter == 0)) return RF_OK;
  if (!isfinite(slope)) return ERR(c, RF_ERANGE, "%s: scl_slope is %g, want finite", c->path, slope);
  if (!isfinite(inter)) return ERR(c, RF_ERANGE, "%s: scl_inter is %g, want finite", c->path, inter);
  c->layout.scaled = 1;
  c->layout.slope = slope;
  c->layout.inter = inter;
  return RF_OK;
}

static rf_status check_offset(nifti_ctx *c) {
  double off = get_f32(c, 108), min = c->pair ? 0 : HDR_SIZE;
  if (!isfinite(off) || off != floor(off) || off < min || off > 1e15)
    return ERR(c, RF_EFORMAT, "%s: vox_offset is %g, want a whole number >= %g", c->path, off,
               min);
  c->vox_offset = off;
  return RF_OK;
}

static rf_status header_info(nifti_ctx *c, rf_volume_info *info) {
  rf_status s;
  if ((s = check_ident(c)) || (s = check_dims(c)) || (s = check_type(c)) ||
      (s = check_scaling(c)) || (s = check_offset(c)))
    return s;
  for (int a = 0; a < 3; a++) {
    double p = get_f32(c, 76 + 4 * (size_t)(a + 1));
    if (a < c->dim[0] && !rf__spacing_ok(p)) {
      char field[16];
      snprintf(field, sizeof field, "pixdim[%d]", a + 1);
      return rf__spacing_error(c->errbuf, c->errlen, c->path, field, p);
    }
    info->dims[a] = c->dim[a + 1];
    info->spacing[a] = a < c->dim[0] ? p : 1.0;
  }
  c->layout.big_endian = c->swap == rf__host_little();
  info->dtype = rf__layout_dtype(&c->layout);
  if ((s = rf_volume_info_check(info)) != RF_OK)
    return ERR(c, s, "%s: dim %lld x %lld x %lld is too large", c->path, (long long)info->dims[0],
               (long long)info->dims[1], (long long)info->dims[2]);
  return RF_OK;
}

/* ---- data ---------------------------------------------------------------- */

static int is_gzip(FILE *f) {
  unsigned char m[2] = {0, 0};
  size_t n = fread(m, 1, 2, f);
  int gz = n == 2 && m[0] == 0x1f && m[1] == 0x8b;
  rewind(f);
  return gz;
}

/* The .img beside a .hdr (same gzip suffix, same case). */
static rf_status open_image(nifti_ctx *c, FILE **f) {
  size_t n = strlen(c->path), cut = rf__has_ext(c->path, ".hdr.gz") ? 7 : 4;
  char *img = malloc(n + 1), what[1024];
  rf_status s;
  if (!img) return ERR(c, RF_ENOMEM, "%s: out of memory", c->path);
  memcpy(img, c->path, n + 1);
  if (!rf__has_ext(c->path, ".hdr") && !rf__has_ext(c->path, ".hdr.gz")) {
    free(img);
    return ERR(c, RF_EFORMAT, "%s: magic \"ni1\" (separate image) needs a .hdr name", c->path);
  }
  memcpy(img + n - cut, c->path[n - cut + 1] == 'H' ? ".IMG" : ".img", 4);
  snprintf(what, sizeof what, "%s: image file %s", c->path, img);
  s = rf__open_regular(img, what, f, c->errbuf, c->errlen);
  free(img);
  return s;
}

/* Can a file of `have` bytes (compressed or not) hold vox_offset bytes and
 * the volume? */
static rf_status check_size(nifti_ctx *c, rf__stream *st, const rf_volume_info *in,
                            long long have) {
  size_t want;
  rf_status s = rf__check_stored(c->path, st, &c->layout, in, -1, &want);
  double need = c->vox_offset + (double)want;
  if (s != RF_OK || have < 0) return s;
  if (!st->gz && (double)have < need)
    return ERR(c, RF_ETRUNC, "%s: file is %lld bytes, but vox_offset %.0f and the %s volume "
               "need %.0f", c->path, have, c->vox_offset, rf__stype_name(c->layout.type), need);
  if (st->gz && (double)have * RF__GZ_MAX_RATIO + 1024.0 < need)
    return ERR(c, RF_ETRUNC, "%s: %lld bytes of gzip data cannot hold the %.0f bytes the header "
               "describes", c->path, have, need);
  return RF_OK;
}

static int nifti_probe(const char *path, const unsigned char *head, size_t n) {
  static const uint32_t sizes[] = {348, 0x5c010000u, 540, 0x1c020000u};
  if (n >= HDR_SIZE) {
    uint32_t v;
    memcpy(&v, head, 4);
    for (int i = 0; i < 4; i++)
      if (v == sizes[i] && (memcmp(head + 344, "n+1", 4) == 0 || memcmp(head + 344, "ni1", 4) == 0 ||
                            memcmp(head + 4, "n+2", 4) == 0))
        return RF__PROBE_MAGIC;
  }
  if (rf__has_ext(path, ".nii") || rf__has_ext(path, ".nii.gz") || rf__has_ext(path, ".hdr.gz"))
    return RF__PROBE_EXT;
  return RF__PROBE_NO;
}

/* Check the size and skip to the voxels, leaving st at the first one. A
 * single-volume gzip file is read to its end, so its CRC is checked; later
 * volumes of a 4-D file are never decompressed. */
static rf_status seek_volume(nifti_ctx *c, rf__slabsrc *src, long long have) {
  unsigned long long skip = (unsigned long long)c->vox_offset - (c->pair ? 0 : HDR_SIZE), got;
  rf_status s;
  src->layout = c->layout;
  if ((s = check_size(c, &src->st, &src->info, have)) != RF_OK) return s;
  if ((s = rf__stream_skip(&src->st, skip, &got)) != RF_OK) return s;
  if (got < skip)
    return ERR(c, RF_ETRUNC, "%s: data ends before vox_offset %.0f", c->path, c->vox_offset);
  src->check_end = 1;
  for (int i = 4; i <= 7; i++)
    if (c->dim[i] > 1) src->check_end = 0;
  return RF_OK;
}

/* A .hdr/.img pair: the header's stream is done with; the image's is kept. */
static rf_status open_pair_stream(nifti_ctx *c, rf__slabsrc *src) {
  rf_status s;
  long long have;
  rf__stream_close(&src->st);
  src->have_stream = 0;
  if ((s = open_image(c, &src->data)) != RF_OK) return s;
  have = rf__bytes_left(src->data);
  s = rf__stream_init(&src->st, src->data, is_gzip(src->data) ? "gzip" : NULL, c->path,
                      c->errbuf, c->errlen);
  if (s != RF_OK) return s;
  src->have_stream = 1;
  return seek_volume(c, src, have);
}

static rf_status nifti_stream_run(nifti_ctx *c, FILE *f, rf__slabsrc *src) {
  size_t got;
  long long have = rf__bytes_left(f);
  rf_status s = rf__stream_init(&src->st, f, is_gzip(f) ? "gzip" : NULL, c->path, c->errbuf,
                                c->errlen);
  if (s != RF_OK) return s;
  src->have_stream = 1;
  if ((s = rf__stream_read(&src->st, c->h, HDR_SIZE, &got)) != RF_OK) return s;
  if (got < HDR_SIZE)
    return ERR(c, got ? RF_ETRUNC : RF_EFORMAT, "%s: file ends after %zu of the 348 header bytes",
               c->path, got);
  if ((s = header_info(c, &src->info)) != RF_OK) return s;
  return c->pair ? open_pair_stream(c, src) : seek_volume(c, src, have);
}

static rf_status nifti_open_stream(FILE *f, const char *path, const rf_read_hints *hints,
                                   rf__slabsrc *src, char *errbuf, size_t errlen) {
  nifti_ctx *c = calloc(1, sizeof *c);
  rf_status s;
  (void)hints; /* NIfTI says everything itself */
  if (!c) return rf__errf(errbuf, errlen, RF_ENOMEM, "%s: out of memory", path);
  c->path = path, c->errbuf = errbuf, c->errlen = errlen;
  if ((s = nifti_stream_run(c, f, src)) != RF_OK) rf__slabsrc_close(src);
  free(c);
  return s;
}

static rf_status nifti_read(FILE *f, const char *path, const rf_read_hints *hints, rf_volume **out,
                            char *errbuf, size_t errlen) {
  return rf__read_streamed(nifti_open_stream, f, path, hints, out, errbuf, errlen);
}

const rf__reader rf__reader_nifti = {"nifti", nifti_probe, nifti_read, nifti_open_stream};
