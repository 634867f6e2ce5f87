/* MetaImage reader (ITK/MetaIO): "Key = Value" headers, with the data after
 * the header (.mha, ElementDataFile = LOCAL) or in a file beside it (.mhd,
 * relative to the header's directory); MET_UCHAR, CHAR, USHORT, SHORT, UINT,
 * INT, FLOAT and DOUBLE (CHAR, UINT, INT and DOUBLE become float32); either
 * byte order; zlib CompressedData; HeaderSize (-1: the data ends the file);
 * 1- to 3-D; spacing from ElementSpacing. The header ends at ElementDataFile,
 * as in MetaIO. Known fields are checked; fields RayFront has no use for
 * (origin, orientation, names) and user fields are skipped, as MetaIO does.
 * Lines and the header are bounded, sizes checked against the file before
 * anything is allocated. */
#include <ctype.h>
#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "readers/readers.h"
#include "rf_internal.h"

#define LINE_CAP 4096
#define MAX_LINES 1024

typedef struct mha_ctx {
  const char *path;
  char *errbuf;
  size_t errlen;
  unsigned seen;
  int ndims, nsizes, nspacing, compressed, msb, binary;
  int64_t sizes[3];
  double spacing[3];
  long long header_size, compressed_size;
  int have_file, local;
  rf__layout layout;
  char line[LINE_CAP];
  char data_file[LINE_CAP];
} mha_ctx;

#define ERR(c, s, ...) rf__errf((c)->errbuf, (c)->errlen, (s), __VA_ARGS__)

/* ---- values -------------------------------------------------------------- */

static rf_status parse_bool(mha_ctx *c, const char *key, const char *v, int *out) {
  static const char *const t[] = {"true", "1", "yes"}, *const f[] = {"false", "0", "no"};
  for (int i = 0; i < 3; i++) {
    if (strcasecmp(v, t[i]) == 0) return *out = 1, RF_OK;
    if (strcasecmp(v, f[i]) == 0) return *out = 0, RF_OK;
  }
  return ERR(c, RF_EFORMAT, "%s: %s is '%.40s', want True or False", c->path, key, v);
}

static rf_status parse_ll(mha_ctx *c, const char *key, const char *v, long long min,
                          long long *out) {
  char *end;
  errno = 0;
  *out = strtoll(v, &end, 10);
  if (end == v || *end) return ERR(c, RF_EFORMAT, "%s: %s '%.40s' is not an integer", c->path, key, v);
  if (errno == ERANGE) return ERR(c, RF_EOVERFLOW, "%s: %s '%.40s' overflows", c->path, key, v);
  if (*out < min) return ERR(c, RF_ERANGE, "%s: %s is %lld, want >= %lld", c->path, key, *out, min);
  return RF_OK;
}

/* Up to max numbers separated by blanks into out; their count in *n. */
static rf_status parse_numbers(mha_ctx *c, const char *key, const char *v, double *out, int max,
                               int *n) {
  *n = 0;
  for (;;) {
    char *end;
    while (isspace((unsigned char)*v)) v++;
    if (!*v) return RF_OK;
    double x = strtod(v, &end);
    if (end == v || (*end && !isspace((unsigned char)*end)))
      return ERR(c, RF_EFORMAT, "%s: %s has a value that is not a number: '%.40s'", c->path, key, v);
    if (*n == max) return ERR(c, RF_EFORMAT, "%s: %s has more than %d values", c->path, key, max);
    out[(*n)++] = x;
    v = end;
  }
}

/* ---- fields -------------------------------------------------------------- */

typedef rf_status (*field_fn)(mha_ctx *c, const char *key, const char *v);

static rf_status f_object(mha_ctx *c, const char *key, const char *v) {
  if (strcasecmp(v, "Image") == 0) return RF_OK;
  return ERR(c, RF_EFORMAT, "%s: %s is '%.40s', want Image", c->path, key, v);
}

static rf_status f_ndims(mha_ctx *c, const char *key, const char *v) {
  long long d;
  rf_status s = parse_ll(c, key, v, 1, &d);
  if (s != RF_OK) return s;
  if (d > 3) return ERR(c, RF_EFORMAT, "%s: %s is %lld, only 1 to 3 are supported", c->path, key, d);
  c->ndims = (int)d;
  return RF_OK;
}

static rf_status f_dimsize(mha_ctx *c, const char *key, const char *v) {
  double d[3];
  rf_status s = parse_numbers(c, key, v, d, 3, &c->nsizes);
  for (int i = 0; s == RF_OK && i < c->nsizes; i++) {
    if (d[i] != floor(d[i]) || d[i] < 1 || d[i] > 9e15)
      return ERR(c, RF_ERANGE, "%s: %s value %g is not a whole number >= 1", c->path, key, d[i]);
    c->sizes[i] = (int64_t)d[i];
  }
  return s;
}

static rf_status f_spacing(mha_ctx *c, const char *key, const char *v) {
  rf_status s = parse_numbers(c, key, v, c->spacing, 3, &c->nspacing);
  for (int i = 0; s == RF_OK && i < c->nspacing; i++)
    if (!rf__spacing_ok(c->spacing[i]))
      return rf__spacing_error(c->errbuf, c->errlen, c->path, key, c->spacing[i]);
  return s;
}

static rf_status f_type(mha_ctx *c, const char *key, const char *v) {
  static const struct {
    const char *name;
    rf__stype type;
  } types[] = {{"MET_UCHAR", RF__ST_U8},  {"MET_CHAR", RF__ST_S8},  {"MET_USHORT", RF__ST_U16},
               {"MET_SHORT", RF__ST_S16}, {"MET_UINT", RF__ST_U32}, {"MET_INT", RF__ST_S32},
               {"MET_FLOAT", RF__ST_F32}, {"MET_DOUBLE", RF__ST_F64}};
  for (size_t i = 0; i < sizeof types / sizeof types[0]; i++)
    if (strcmp(v, types[i].name) == 0) return c->layout.type = types[i].type, RF_OK;
  if (strncmp(v, "MET_", 4) == 0)
    return ERR(c, RF_EDTYPE, "%s: %s %.40s is not supported (want MET_UCHAR, CHAR, USHORT, "
               "SHORT, UINT, INT, FLOAT or DOUBLE)", c->path, key, v);
  return ERR(c, RF_EDTYPE, "%s: %s '%.40s' is not a MetaImage type", c->path, key, v);
}

static rf_status f_msb(mha_ctx *c, const char *key, const char *v) {
  return parse_bool(c, key, v, &c->msb);
}
static rf_status f_compressed(mha_ctx *c, const char *key, const char *v) {
  return parse_bool(c, key, v, &c->compressed);
}
static rf_status f_binary(mha_ctx *c, const char *key, const char *v) {
  rf_status s = parse_bool(c, key, v, &c->binary);
  if (s == RF_OK && !c->binary)
    return ERR(c, RF_EFORMAT, "%s: %s False (text voxels) is not supported", c->path, key);
  return s;
}
static rf_status f_csize(mha_ctx *c, const char *key, const char *v) {
  return parse_ll(c, key, v, 0, &c->compressed_size);
}
static rf_status f_hsize(mha_ctx *c, const char *key, const char *v) {
  return parse_ll(c, key, v, -1, &c->header_size);
}

static rf_status f_channels(mha_ctx *c, const char *key, const char *v) {
  long long n;
  rf_status s = parse_ll(c, key, v, 1, &n);
  if (s == RF_OK && n != 1)
    return ERR(c, RF_EFORMAT, "%s: %s is %lld, only scalar (1) volumes are supported", c->path,
               key, n);
  return s;
}

/* Orientation is not applied, but an oblique one is refused, as in NRRD. */
static rf_status f_matrix(mha_ctx *c, const char *key, const char *v) {
  double m[9];
  int n;
  rf_status s = parse_numbers(c, key, v, m, 9, &n);
  if (s != RF_OK) return s;
  int d = n == 9 ? 3 : n == 4 ? 2 : n == 1 ? 1 : 0;
  if (!d) return ERR(c, RF_EFORMAT, "%s: %s has %d values, want 1, 4 or 9", c->path, key, n);
  for (int r = 0; r < d; r++) {
    int big = 0;
    for (int k = 0; k < d; k++) {
      if (!isfinite(m[r * d + k])) return ERR(c, RF_ERANGE, "%s: %s is not finite", c->path, key);
      big += fabs(m[r * d + k]) > 1e-6;
    }
    if (big != 1)
      return ERR(c, RF_EFORMAT, "%s: %s is not axis-aligned (oblique volumes are not supported)",
                 c->path, key);
  }
  return RF_OK;
}

static rf_status f_datafile(mha_ctx *c, const char *key, const char *v) {
  if (!*v) return ERR(c, RF_EFORMAT, "%s: %s is empty", c->path, key);
  if (strncmp(v, "LIST", 4) == 0 && (!v[4] || isspace((unsigned char)v[4])))
    return ERR(c, RF_EFORMAT, "%s: %s LIST (one file per slice) is not supported", c->path, key);
  if (strchr(v, '%'))
    return ERR(c, RF_EFORMAT, "%s: %s pattern '%.40s' (one file per slice) is not supported",
               c->path, key, v);
  c->local = strcmp(v, "LOCAL") == 0;
  memcpy(c->data_file, v, strlen(v) + 1); /* v is part of a LINE_CAP line */
  c->have_file = 1;
  return RF_OK;
}

static rf_status f_ignore(mha_ctx *c, const char *key, const char *v) {
  (void)c, (void)key, (void)v;
  return RF_OK;
}

static const struct field {
  const char *key;
  int id; /* duplicates check; -1: not checked */
  field_fn fn;
} fields[] = {
    {"ObjectType", 0, f_object},
    {"NDims", 1, f_ndims},
    {"DimSize", 2, f_dimsize},
    {"ElementSpacing", 3, f_spacing},
    {"ElementType", 4, f_type},
    {"BinaryDataByteOrderMSB", 5, f_msb},
    {"ElementByteOrderMSB", 5, f_msb},
    {"ByteOrderMSB", 5, f_msb},
    {"CompressedData", 6, f_compressed},
    {"CompressedDataSize", 7, f_csize},
    {"HeaderSize", 8, f_hsize},
    {"BinaryData", 9, f_binary},
    {"ElementNumberOfChannels", 10, f_channels},
    {"TransformMatrix", 11, f_matrix},
    {"Rotation", 11, f_matrix},
    {"Orientation", 11, f_matrix},
    {"ElementDataFile", 12, f_datafile},
};

/* ---- header -------------------------------------------------------------- */

/* 1 a line, 0 end of file, -1 too long, -2 a NUL byte. */
static int read_line(FILE *f, char *buf, size_t cap) {
  size_t n = 0;
  int ch;
  while ((ch = getc(f)) != EOF && ch != '\n') {
    if (ch == '\0') return -2;
    if (n + 1 >= cap) return -1;
    buf[n++] = (char)ch;
  }
  if (ch == EOF && n == 0) return 0;
  buf[n] = '\0';
  return 1;
}

static char *trim(char *s) {
  size_t n;
  while (isspace((unsigned char)*s)) s++;
  n = strlen(s);
  while (n > 0 && isspace((unsigned char)s[n - 1])) s[--n] = '\0';
  return s;
}

static rf_status apply_line(mha_ctx *c, int lineno) {
  char *eq = strchr(c->line, '=');
  if (!eq) {
    if (!*trim(c->line)) return RF_OK; /* blank */
    return ERR(c, RF_EFORMAT, "%s: header line %d is not 'Key = Value': '%.40s'", c->path, lineno,
               trim(c->line));
  }
  *eq = '\0';
  char *key = trim(c->line), *val = trim(eq + 1);
  for (size_t i = 0; i < sizeof fields / sizeof fields[0]; i++) {
    if (strcmp(key, fields[i].key) != 0) continue;
    if (c->seen & (1u << fields[i].id))
      return ERR(c, RF_EFORMAT, "%s: field %s appears twice", c->path, key);
    c->seen |= 1u << fields[i].id;
    return fields[i].fn(c, key, val);
  }
  return f_ignore(c, key, val); /* MetaIO keeps unknown fields as user fields */
}

static rf_status parse_header(mha_ctx *c, FILE *f) {
  for (int lineno = 1; !c->have_file; lineno++) {
    rf_status s;
    if (lineno > MAX_LINES)
      return ERR(c, RF_EFORMAT, "%s: header is longer than %d lines", c->path, MAX_LINES);
    int r = read_line(f, c->line, sizeof c->line);
    if (r == 0) return ERR(c, RF_EFORMAT, "%s: missing ElementDataFile field", c->path);
    if (r == -1)
      return ERR(c, RF_EFORMAT, "%s: header line %d is longer than %d bytes", c->path, lineno,
                 LINE_CAP - 1);
    if (r == -2) return ERR(c, RF_EFORMAT, "%s: header line %d contains a NUL byte", c->path, lineno);
    if ((s = apply_line(c, lineno)) != RF_OK) return s;
  }
  return RF_OK;
}

static rf_status header_info(mha_ctx *c, rf_volume_info *info) {
  rf_status s;
  if (!c->ndims) return ERR(c, RF_EFORMAT, "%s: missing NDims field", c->path);
  if (!(c->seen & (1u << 2))) return ERR(c, RF_EFORMAT, "%s: missing DimSize field", c->path);
  if (!c->layout.type) return ERR(c, RF_EFORMAT, "%s: missing ElementType field", c->path);
  if (c->nsizes != c->ndims)
    return ERR(c, RF_EFORMAT, "%s: DimSize has %d values, NDims is %d", c->path, c->nsizes, c->ndims);
  if (c->nspacing && c->nspacing != c->ndims)
    return ERR(c, RF_EFORMAT, "%s: ElementSpacing has %d values, NDims is %d", c->path,
               c->nspacing, c->ndims);
  if (c->compressed && c->header_size != 0)
    return ERR(c, RF_EFORMAT, "%s: HeaderSize with CompressedData is not supported", c->path);
  for (int a = 0; a < 3; a++) {
    info->dims[a] = a < c->ndims ? c->sizes[a] : 1;
    info->spacing[a] = a < c->nspacing ? c->spacing[a] : 1.0;
  }
  c->layout.big_endian = c->msb;
  info->dtype = rf__layout_dtype(&c->layout);
  if ((s = rf_volume_info_check(info)) != RF_OK)
    return ERR(c, s, "%s: DimSize %lld %lld %lld is too large", c->path, (long long)info->dims[0],
               (long long)info->dims[1], (long long)info->dims[2]);
  return RF_OK;
}

/* ---- data ---------------------------------------------------------------- */

static rf_status open_data(mha_ctx *c, FILE *hdr, FILE **df) {
  char *full, what[LINE_CAP + 64];
  rf_status s;
  if (c->local) return *df = hdr, RF_OK;
  if (!(full = rf__path_beside(c->path, c->data_file)))
    return ERR(c, RF_ENOMEM, "%s: out of memory", c->path);
  snprintf(what, sizeof what, "%s: ElementDataFile '%s'", c->path, full);
  s = rf__open_regular(full, what, df, c->errbuf, c->errlen);
  free(full);
  return s;
}

/* Position f at the voxels and say how many bytes of data there are. */
static rf_status seek_data(mha_ctx *c, FILE *f, size_t want, long long *have) {
  long long left = rf__bytes_left(f), skip = c->header_size;
  if (skip == -1) skip = left >= 0 && (unsigned long long)left >= want ? left - (long long)want : 0;
  if (left >= 0 && skip > left)
    return ERR(c, RF_ETRUNC, "%s: HeaderSize %lld is beyond the end of the data", c->path, skip);
  if (skip > 0 && fseeko(f, (off_t)skip, SEEK_CUR) != 0)
    return ERR(c, RF_EIO, "%s: cannot seek: %s", c->path, strerror(errno));
  *have = left < 0 ? -1 : left - skip;
  if (c->compressed && c->compressed_size > 0 && (*have < 0 || c->compressed_size < *have))
    *have = c->compressed_size;
  return RF_OK;
}

static int mha_probe(const char *path, const unsigned char *head, size_t n) {
  static const char *const first[] = {"ObjectType", "NDims", "Comment"};
  size_t i = 0;
  while (i < n && isspace(head[i])) i++;
  for (int k = 0; k < 3; k++) {
    size_t m = strlen(first[k]);
    if (n - i >= m && memcmp(head + i, first[k], m) == 0) return RF__PROBE_MAGIC;
  }
  if (rf__has_ext(path, ".mha") || rf__has_ext(path, ".mhd")) return RF__PROBE_EXT;
  return RF__PROBE_NO;
}

/* Open the data and check it can hold the volume, leaving the stream at the
 * first voxel. */
static rf_status open_data_stream(mha_ctx *c, FILE *hdr, rf__slabsrc *src) {
  FILE *df = NULL;
  long long have = -1;
  size_t want;
  rf_status s;
  if ((s = open_data(c, hdr, &df)) != RF_OK) return s;
  if (df != hdr) src->data = df;
  if ((s = rf__stream_init(&src->st, df, c->compressed ? "zlib" : NULL, c->path, c->errbuf,
                           c->errlen)) != RF_OK)
    return s;
  src->have_stream = 1;
  if ((s = rf__check_stored(c->path, &src->st, &src->layout, &src->info, -1, &want)) != RF_OK)
    return s;
  if ((s = seek_data(c, df, want, &have)) != RF_OK) return s;
  src->check_end = 1;
  return rf__check_stored(c->path, &src->st, &src->layout, &src->info, have, &want);
}

static rf_status mha_open_stream(FILE *f, const char *path, const rf_read_hints *hints,
                                 rf__slabsrc *src, char *errbuf, size_t errlen) {
  mha_ctx *c = calloc(1, sizeof *c);
  rf_status s;
  (void)hints; /* MetaImage says everything itself */
  if (!c) return rf__errf(errbuf, errlen, RF_ENOMEM, "%s: out of memory", path);
  c->path = path, c->errbuf = errbuf, c->errlen = errlen, c->binary = 1;
  if ((s = parse_header(c, f)) == RF_OK && (s = header_info(c, &src->info)) == RF_OK) {
    src->layout = c->layout;
    s = open_data_stream(c, f, src);
  }
  if (s != RF_OK) rf__slabsrc_close(src);
  free(c);
  return s;
}

static rf_status mha_read(FILE *f, const char *path, const rf_read_hints *hints, rf_volume **out,
                          char *errbuf, size_t errlen) {
  return rf__read_streamed(mha_open_stream, f, path, hints, out, errbuf, errlen);
}

const rf__reader rf__reader_metaimage = {"metaimage", mha_probe, mha_read, mha_open_stream};
