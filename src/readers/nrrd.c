/* NRRD reader (teem's format, NRRD0001..NRRD0005): attached headers (.nrrd)
 * and detached ones (.nhdr, "data file:" relative to the header's
 * directory); raw, gzip and ascii encodings; 8-, 16- and 32-bit integers,
 * float and double in either byte order (int8, int32, uint32 and double
 * become float32: decode.c); 3-D only; spacing from "spacings" or from the
 * lengths of axis-aligned "space directions"; "line skip" and "byte skip".
 *
 * Written to survive hostile input: lines are bounded (LINE_CAP), the header
 * is bounded (MAX_LINES), every number is range-checked, sizes are checked
 * for overflow and against the bytes actually present before anything big is
 * allocated, and every rejection is one line naming the file and the problem.
 */
#include <ctype.h>
#include <errno.h>
#include <limits.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <zlib.h>

#include "readers/readers.h"
#include "rf_internal.h"

#define LINE_CAP 4096     /* longest header line, terminator included */
#define MAX_LINES 4096    /* longest header */
#define MAX_AXES 16       /* most values parsed from a per-axis field */
#define TOKEN_CAP 128    /* longest ascii value */

enum { ENC_NONE, ENC_RAW, ENC_GZIP, ENC_ASCII };
enum { END_NONE, END_LITTLE, END_BIG };

typedef struct nrrd_hdr {
  rf__stype stype;
  int have_type, dimension, encoding, endian;
  int nsizes, nspacings, ndirs;
  int64_t sizes[MAX_AXES];
  double spacings[MAX_AXES], dirlen[MAX_AXES];
  long long line_skip, byte_skip;
  int have_data_file;
  char data_file[LINE_CAP];
} nrrd_hdr;

typedef struct nrrd_ctx {
  const char *path;
  char *errbuf;
  size_t errlen;
  unsigned seen; /* bit per field id: duplicates */
  nrrd_hdr h;
  rf__layout layout;
  char line[LINE_CAP];
} nrrd_ctx;

#define ERR(c, s, ...) rf__errf((c)->errbuf, (c)->errlen, (s), __VA_ARGS__)

/* ---- numbers ---------------------------------------------------------- */

/* Split the next whitespace-separated token off *s into tok (bounded). */
static int next_token(const char **s, char *tok, size_t cap) {
  const char *p = *s;
  size_t n = 0;
  while (isspace((unsigned char)*p)) p++;
  if (!*p) return 0;
  while (*p && !isspace((unsigned char)*p)) {
    if (n + 1 < cap) tok[n++] = *p;
    p++;
  }
  tok[n] = '\0';
  *s = p;
  return 1;
}

static rf_status parse_int(nrrd_ctx *c, const char *field, const char *tok, long long *out) {
  char *end;
  errno = 0;
  *out = strtoll(tok, &end, 10);
  if (end == tok || *end)
    return ERR(c, RF_EFORMAT, "%s: %s '%.40s' is not an integer", c->path, field, tok);
  if (errno == ERANGE) return ERR(c, RF_EOVERFLOW, "%s: %s '%.40s' overflows", c->path, field, tok);
  return RF_OK;
}

static rf_status parse_double(nrrd_ctx *c, const char *field, const char *tok, double *out) {
  char *end;
  *out = strtod(tok, &end);
  if (end == tok || *end)
    return ERR(c, RF_EFORMAT, "%s: %s '%.40s' is not a number", c->path, field, tok);
  return RF_OK;
}

/* ---- fields ----------------------------------------------------------- */

typedef rf_status (*field_fn)(nrrd_ctx *c, const char *val);

/* Every NRRD type spelling, by the type it names; stype 0: a valid NRRD
 * type that RayFront does not read. */
static const struct {
  rf__stype stype;
  const char *names[8];
} nrrd_types[] = {
    {RF__ST_U8, {"uchar", "unsigned char", "uint8", "uint8_t"}},
    {RF__ST_S8, {"signed char", "int8", "int8_t"}},
    {RF__ST_U16, {"ushort", "unsigned short", "unsigned short int", "uint16", "uint16_t"}},
    {RF__ST_S16, {"short", "short int", "signed short", "signed short int", "int16", "int16_t"}},
    {RF__ST_U32, {"uint", "unsigned int", "uint32", "uint32_t"}},
    {RF__ST_S32, {"int", "signed int", "int32", "int32_t"}},
    {RF__ST_F32, {"float"}},
    {RF__ST_F64, {"double"}},
    {0, {"block"}},
    {0,
     {"longlong", "long long", "long long int", "signed long long", "signed long long int", "int64",
      "int64_t"}},
    {0, {"ulonglong", "unsigned long long", "unsigned long long int", "uint64", "uint64_t"}},
};

static rf_status f_type(nrrd_ctx *c, const char *val) {
  for (size_t i = 0; i < sizeof nrrd_types / sizeof nrrd_types[0]; i++) {
    for (const char *const *n = nrrd_types[i].names; *n; n++) {
      if (strcmp(val, *n) != 0) continue;
      if (!nrrd_types[i].stype)
        return ERR(c, RF_EDTYPE,
                   "%s: unsupported type '%s' (want an 8-, 16- or 32-bit integer, float or "
                   "double)",
                   c->path, val);
      c->h.stype = nrrd_types[i].stype;
      c->h.have_type = 1;
      return RF_OK;
    }
  }
  return ERR(c, RF_EDTYPE, "%s: unknown type '%.40s'", c->path, val);
}

static rf_status f_dimension(nrrd_ctx *c, const char *val) {
  long long d;
  rf_status s = parse_int(c, "dimension", val, &d);
  if (s != RF_OK) return s;
  if (d != 3) return ERR(c, RF_EFORMAT, "%s: dimension is %lld, only 3 is supported", c->path, d);
  c->h.dimension = 3;
  return RF_OK;
}

static rf_status f_sizes(nrrd_ctx *c, const char *val) {
  char tok[LINE_CAP]; /* a value is part of a line: never truncated */
  long long v;
  rf_status s;
  while (next_token(&val, tok, sizeof tok)) {
    if (c->h.nsizes == MAX_AXES)
      return ERR(c, RF_EFORMAT, "%s: sizes field has too many values", c->path);
    if ((s = parse_int(c, "size", tok, &v)) != RF_OK) return s;
    if (v < 1) return ERR(c, RF_ERANGE, "%s: size %lld must be >= 1", c->path, v);
    c->h.sizes[c->h.nsizes++] = v;
  }
  return RF_OK;
}

static rf_status f_spacings(nrrd_ctx *c, const char *val) {
  char tok[LINE_CAP]; /* a value is part of a line: never truncated */
  double v;
  rf_status s;
  while (next_token(&val, tok, sizeof tok)) {
    if (c->h.nspacings == MAX_AXES)
      return ERR(c, RF_EFORMAT, "%s: spacings field has too many values", c->path);
    if ((s = parse_double(c, "spacing", tok, &v)) != RF_OK) return s;
    if (!rf__spacing_ok(v)) return rf__spacing_error(c->errbuf, c->errlen, c->path, "spacings", v);
    c->h.spacings[c->h.nspacings++] = v;
  }
  return RF_OK;
}

/* One "(x,y,z)" vector: its length, and which world axis it lies along (-1
 * if it is not axis-aligned). */
static rf_status parse_direction(nrrd_ctx *c, const char *tok, double *len, int *axis) {
  double v[3], big = 0;
  int n = 0, nbig = 0;
  const char *p = tok + 1;
  if (strcmp(tok, "none") == 0)
    return ERR(c, RF_EFORMAT, "%s: space direction 'none' (only spatial axes are supported)",
               c->path);
  if (tok[0] != '(' || tok[strlen(tok) - 1] != ')')
    return ERR(c, RF_EFORMAT, "%s: space direction '%.40s' is not a vector '(x,y,z)'", c->path,
               tok);
  while (*p != ')') {
    char *end;
    double x = strtod(p, &end);
    if (end == p || (*end != ',' && *end != ')') || n == 3)
      return ERR(c, RF_EFORMAT, "%s: space direction '%.40s' is not a 3-vector", c->path, tok);
    if (!isfinite(x))
      return ERR(c, RF_ERANGE, "%s: space direction '%.40s' is not finite", c->path, tok);
    v[n++] = x;
    p = *end == ',' ? end + 1 : end;
  }
  if (n != 3)
    return ERR(c, RF_EFORMAT, "%s: space direction '%.40s' is not a 3-vector", c->path, tok);
  *axis = -1;
  for (int i = 0; i < 3; i++) big = fabs(v[i]) > big ? fabs(v[i]) : big;
  /* Scaled by the largest component, so no square under- or overflows. */
  *len = big > 0 ? big * sqrt((v[0] / big) * (v[0] / big) + (v[1] / big) * (v[1] / big) +
                              (v[2] / big) * (v[2] / big))
                 : 0.0;
  for (int i = 0; i < 3; i++)
    if (fabs(v[i]) > 1e-6 * big) *axis = i, nbig++;
  if (nbig != 1) *axis = -1;
  if (!(*len > 0))
    return ERR(c, RF_ERANGE, "%s: space direction '%.40s' has zero length", c->path, tok);
  return RF_OK;
}

/* The next "(x, y, z)" vector (blanks dropped) or other word of a space
 * directions value, into tok. */
static int next_vector(const char **s, char *tok, size_t cap) {
  const char *p = *s;
  size_t n = 0;
  while (isspace((unsigned char)*p)) p++;
  if (!*p) return 0;
  int vec = *p == '(';
  while (*p && (vec ? *p != ')' : !isspace((unsigned char)*p))) {
    if (!isspace((unsigned char)*p) && n + 2 < cap) tok[n++] = *p;
    p++;
  }
  if (vec && *p == ')') tok[n++] = *p++;
  tok[n] = '\0';
  *s = p;
  return 1;
}

static rf_status f_directions(nrrd_ctx *c, const char *val) {
  char tok[LINE_CAP];
  unsigned used = 0;
  rf_status s;
  while (next_vector(&val, tok, sizeof tok)) {
    double len = 0;
    int axis = -1;
    if (c->h.ndirs == 3)
      return ERR(c, RF_EFORMAT, "%s: space directions has more than 3 vectors", c->path);
    if ((s = parse_direction(c, tok, &len, &axis)) != RF_OK) return s;
    if (axis < 0 || (used & (1u << axis)))
      return ERR(c, RF_EFORMAT,
                 "%s: space directions are not axis-aligned (oblique volumes are not supported)",
                 c->path);
    used |= 1u << axis;
    if (!rf__spacing_ok(len))
      return rf__spacing_error(c->errbuf, c->errlen, c->path, "space directions", len);
    c->h.dirlen[c->h.ndirs++] = len;
  }
  return RF_OK;
}

static rf_status f_endian(nrrd_ctx *c, const char *val) {
  if (strcmp(val, "little") == 0)
    c->h.endian = END_LITTLE;
  else if (strcmp(val, "big") == 0)
    c->h.endian = END_BIG;
  else
    return ERR(c, RF_EFORMAT, "%s: unknown endian '%.40s'", c->path, val);
  return RF_OK;
}

static rf_status f_encoding(nrrd_ctx *c, const char *val) {
  static const char *const other[] = {"hex", "bzip2", "bz2", "zrl"};
  if (strcmp(val, "raw") == 0)
    c->h.encoding = ENC_RAW;
  else if (strcmp(val, "gzip") == 0 || strcmp(val, "gz") == 0)
    c->h.encoding = ENC_GZIP;
  else if (strcmp(val, "ascii") == 0 || strcmp(val, "text") == 0 || strcmp(val, "txt") == 0)
    c->h.encoding = ENC_ASCII;
  else {
    for (size_t i = 0; i < sizeof other / sizeof other[0]; i++)
      if (strcmp(val, other[i]) == 0)
        return ERR(c, RF_EFORMAT, "%s: unsupported encoding '%s' (want raw, gzip or ascii)",
                   c->path, val);
    return ERR(c, RF_EFORMAT, "%s: unknown encoding '%.40s'", c->path, val);
  }
  return RF_OK;
}

static int count_words(const char *s) {
  int n = 0;
  for (int in_word = 0; *s; s++) {
    int space = isspace((unsigned char)*s) != 0;
    n += !space && !in_word;
    in_word = !space;
  }
  return n;
}

static rf_status f_data_file(nrrd_ctx *c, const char *val) {
  if (strcmp(val, "LIST") == 0 || strncmp(val, "LIST ", 5) == 0)
    return ERR(c, RF_EFORMAT, "%s: data file LIST (several data files) is not supported", c->path);
  if (strchr(val, '%') && count_words(val) >= 4)
    return ERR(c, RF_EFORMAT, "%s: data file pattern '%.40s' (several data files) is not supported",
               c->path, val);
  if (!*val) return ERR(c, RF_EFORMAT, "%s: data file field is empty", c->path);
  memcpy(c->h.data_file, val, strlen(val) + 1); /* val is a suffix of a LINE_CAP line */
  c->h.have_data_file = 1;
  return RF_OK;
}

static rf_status f_skip(nrrd_ctx *c, const char *field, const char *val, long long min,
                        long long *out) {
  rf_status s = parse_int(c, field, val, out);
  if (s != RF_OK) return s;
  if (*out < min)
    return ERR(c, RF_EFORMAT, "%s: %s %lld must be >= %lld", c->path, field, *out, min);
  return RF_OK;
}
static rf_status f_line_skip(nrrd_ctx *c, const char *val) {
  return f_skip(c, "line skip", val, 0, &c->h.line_skip);
}
static rf_status f_byte_skip(nrrd_ctx *c, const char *val) {
  return f_skip(c, "byte skip", val, -1, &c->h.byte_skip);
}

/* Kinds say what an axis means; a colour or vector axis is not a volume axis. */
static rf_status f_kinds(nrrd_ctx *c, const char *val) {
  static const char *const spatial[] = {"domain", "space", "time", "???", "none"};
  char tok[LINE_CAP]; /* a value is part of a line: never truncated */
  while (next_token(&val, tok, sizeof tok)) {
    size_t i = 0;
    while (i < sizeof spatial / sizeof spatial[0] && strcmp(tok, spatial[i]) != 0) i++;
    if (i == sizeof spatial / sizeof spatial[0])
      return ERR(c, RF_EFORMAT,
                 "%s: axis kind '%.40s' is not a spatial axis (only scalar volumes are supported)",
                 c->path, tok);
  }
  return RF_OK;
}

/* The fields RayFront reads, by name; id groups aliases for the duplicate
 * check. */
static const struct field {
  const char *name;
  int id;
  field_fn fn;
} fields[] = {
    {"type", 0, f_type},
    {"dimension", 1, f_dimension},
    {"sizes", 2, f_sizes},
    {"spacings", 3, f_spacings},
    {"space directions", 4, f_directions},
    {"endian", 5, f_endian},
    {"encoding", 6, f_encoding},
    {"data file", 7, f_data_file},
    {"datafile", 7, f_data_file},
    {"line skip", 8, f_line_skip},
    {"lineskip", 8, f_line_skip},
    {"byte skip", 9, f_byte_skip},
    {"byteskip", 9, f_byte_skip},
    {"kinds", 10, f_kinds},
};

/* The other NRRD fields: valid, but they change nothing RayFront keeps. */
static const char *const ignored_fields[] = {
    "content",      "number",
    "block size",   "blocksize",
    "space",        "space dimension",
    "thicknesses",  "axis mins",
    "axismins",     "axis maxs",
    "axismaxs",     "centers",
    "centerings",   "labels",
    "units",        "min",
    "max",          "old min",
    "oldmin",       "old max",
    "oldmax",       "sample units",
    "sampleunits",  "space units",
    "space origin", "measurement frame",
};

/* ---- header ----------------------------------------------------------- */

/* One line without its "\n" or "\r\n": 1 a line, 0 end of file, -1 too
 * long, -2 a NUL byte. */
static int read_line(FILE *f, char *buf, size_t cap, size_t *len) {
  size_t n = 0;
  int ch;
  while ((ch = getc(f)) != EOF && ch != '\n') {
    if (ch == '\0') return -2;
    if (n + 1 >= cap) return -1;
    buf[n++] = (char)ch;
  }
  if (ch == EOF && n == 0) return 0;
  if (n > 0 && buf[n - 1] == '\r') n--;
  buf[n] = '\0';
  *len = n;
  return 1;
}

static void trim_right(char *s) {
  size_t n = strlen(s);
  while (n > 0 && isspace((unsigned char)s[n - 1])) s[--n] = '\0';
}

/* Apply one "field: value" line; "key:=value" pairs are skipped. */
static rf_status parse_field(nrrd_ctx *c, char *line, int lineno) {
  char *colon = strstr(line, ": "), *kv = strstr(line, ":=");
  size_t n = strlen(line);
  if (kv && (!colon || kv < colon)) return RF_OK;
  if (!colon && n > 0 && line[n - 1] == ':') colon = line + n - 1;
  if (!colon)
    return ERR(c, RF_EFORMAT, "%s: header line %d is not a field: '%.40s'", c->path, lineno, line);
  *colon = '\0';
  char *val = colon[1] ? colon + 2 : colon + 1;
  while (isspace((unsigned char)*val)) val++;
  trim_right(val);
  for (size_t i = 0; i < sizeof fields / sizeof fields[0]; i++) {
    if (strcmp(line, fields[i].name) != 0) continue;
    if (fields[i].id >= 0) {
      if (c->seen & (1u << fields[i].id))
        return ERR(c, RF_EFORMAT, "%s: field '%s' appears twice", c->path, fields[i].name);
      c->seen |= 1u << fields[i].id;
    }
    return fields[i].fn(c, val);
  }
  for (size_t i = 0; i < sizeof ignored_fields / sizeof ignored_fields[0]; i++)
    if (strcmp(line, ignored_fields[i]) == 0) return RF_OK;
  return ERR(c, RF_EFORMAT, "%s: unknown field '%.40s'", c->path, line);
}

/* The header, up to its blank line (or the end of a detached header). */
static rf_status parse_header(nrrd_ctx *c, FILE *f) {
  size_t len;
  int r = read_line(f, c->line, sizeof c->line, &len);
  if (r != 1 || strncmp(c->line, "NRRD000", 7) != 0 || c->line[7] < '1' || c->line[7] > '5' ||
      c->line[8] != '\0')
    return ERR(c, RF_EFORMAT, "%s: not an NRRD file (no NRRD0001..NRRD0005 magic)", c->path);
  for (int lineno = 2;; lineno++) {
    rf_status s;
    if (lineno > MAX_LINES)
      return ERR(c, RF_EFORMAT, "%s: header is longer than %d lines", c->path, MAX_LINES);
    r = read_line(f, c->line, sizeof c->line, &len);
    if (r == 0 || (r == 1 && len == 0)) return RF_OK;
    if (r == -1)
      return ERR(c, RF_EFORMAT, "%s: header line %d is longer than %d bytes", c->path, lineno,
                 LINE_CAP - 1);
    if (r == -2)
      return ERR(c, RF_EFORMAT, "%s: header line %d contains a NUL byte", c->path, lineno);
    if (c->line[0] == '#') continue;
    if ((s = parse_field(c, c->line, lineno)) != RF_OK) return s;
  }
}

/* The volume shape the parsed header describes, or why it does not. */
static rf_status header_info(nrrd_ctx *c, rf_volume_info *info) {
  const nrrd_hdr *h = &c->h;
  rf_status s;
  if (!h->have_type) return ERR(c, RF_EFORMAT, "%s: missing type field", c->path);
  if (!h->dimension) return ERR(c, RF_EFORMAT, "%s: missing dimension field", c->path);
  if (h->nsizes != 3)
    return ERR(c, RF_EFORMAT, "%s: sizes field has %d values, want 3", c->path, h->nsizes);
  if (!h->encoding) return ERR(c, RF_EFORMAT, "%s: missing encoding field", c->path);
  if (!h->endian && rf__stype_size(h->stype) > 1 && h->encoding != ENC_ASCII)
    return ERR(c, RF_EFORMAT, "%s: missing endian field (needed for type %s)", c->path,
               rf__stype_name(h->stype));
  if (h->nspacings && h->ndirs)
    return ERR(c, RF_EFORMAT, "%s: both spacings and space directions given", c->path);
  if (h->nspacings && h->nspacings != 3)
    return ERR(c, RF_EFORMAT, "%s: spacings field has %d values, want 3", c->path, h->nspacings);
  if (h->ndirs && h->ndirs != 3)
    return ERR(c, RF_EFORMAT, "%s: space directions has %d vectors, want 3", c->path, h->ndirs);
  if (h->byte_skip < 0 && h->encoding != ENC_RAW)
    return ERR(c, RF_EFORMAT, "%s: byte skip -1 needs raw encoding", c->path);
  c->layout.type = h->stype;
  c->layout.big_endian = h->endian == END_BIG;
  info->dtype = rf__layout_dtype(&c->layout);
  for (int a = 0; a < 3; a++) {
    info->dims[a] = h->sizes[a];
    info->spacing[a] = h->nspacings ? h->spacings[a] : h->ndirs ? h->dirlen[a] : 1.0;
  }
  if ((s = rf_volume_info_check(info)) == RF_EOVERFLOW)
    return ERR(c, s, "%s: sizes %lld %lld %lld overflow", c->path, (long long)h->sizes[0],
               (long long)h->sizes[1], (long long)h->sizes[2]);
  if (s != RF_OK)
    return ERR(c, s, "%s: spacing is not a number in [%.15g, %.15g]", c->path, RF_SPACING_MIN,
               RF_SPACING_MAX);
  return RF_OK;
}

/* ---- data ------------------------------------------------------------- */

/* Open the detached data file, relative to the header's directory. */
static rf_status open_data_file(nrrd_ctx *c, FILE **df) {
  char *full = rf__path_beside(c->path, c->h.data_file), what[2 * LINE_CAP + 64];
  rf_status s;
  if (!full) return ERR(c, RF_ENOMEM, "%s: out of memory", c->path);
  snprintf(what, sizeof what, "%s: data file '%s' (%s)", c->path, c->h.data_file, full);
  s = rf__open_regular(full, what, df, c->errbuf, c->errlen);
  free(full);
  return s;
}

static rf_status skip_lines(nrrd_ctx *c, FILE *f) {
  for (long long i = 0; i < c->h.line_skip; i++) {
    int ch;
    while ((ch = getc(f)) != EOF && ch != '\n') {}
    if (ch == EOF)
      return ERR(c, RF_ETRUNC, "%s: data ends within the %lld skipped lines", c->path,
                 c->h.line_skip);
  }
  return RF_OK;
}

/* Seek to the raw data and check that it is all there. */
static rf_status seek_raw(nrrd_ctx *c, FILE *f, size_t want) {
  long long left;
  if (c->h.byte_skip < 0) {
    left = rf__bytes_left(f);
    if (left >= 0 && (unsigned long long)left >= want &&
        fseeko(f, (off_t)(left - (long long)want), SEEK_CUR) != 0)
      return ERR(c, RF_EIO, "%s: cannot seek: %s", c->path, strerror(errno));
  } else if (c->h.byte_skip > 0 && fseeko(f, (off_t)c->h.byte_skip, SEEK_CUR) != 0) {
    return ERR(c, RF_EIO, "%s: cannot seek: %s", c->path, strerror(errno));
  }
  left = rf__bytes_left(f);
  if (left >= 0 && (unsigned long long)left < want)
    return ERR(c, RF_ETRUNC, "%s: data is %lld bytes, expected %zu", c->path, left, want);
  return RF_OK;
}

/* Skip "byte skip" bytes of this encoding's data and check that what is
 * left can hold want stored bytes (a header's claim of a huge volume must not
 * make us allocate it). */
static rf_status prepare(nrrd_ctx *c, FILE *f, rf__stream *st, size_t want) {
  unsigned long long skipped;
  long long left;
  rf_status s;
  if (c->h.encoding == ENC_RAW) return seek_raw(c, f, want);
  if (c->h.encoding == ENC_ASCII) {
    if ((s = rf__stream_skip(st, (unsigned long long)c->h.byte_skip, &skipped)) != RF_OK) return s;
    left = rf__bytes_left(f);
    if (left >= 0 && (double)left < 2.0 * (double)want / (double)rf__stype_size(c->h.stype) - 1)
      return ERR(c, RF_ETRUNC, "%s: %lld bytes of ascii data cannot hold %zu values", c->path,
                 left, want / rf__stype_size(c->h.stype));
    return RF_OK;
  }
  left = rf__bytes_left(f);
  if (left >= 0 && (double)left * RF__GZ_MAX_RATIO + 1024.0 < (double)want + (double)c->h.byte_skip)
    return ERR(c, RF_ETRUNC, "%s: %lld bytes of gzip data cannot hold the expected %zu bytes",
               c->path, left, want);
  return RF_OK;
}

/* The next ascii value (separated by blanks or commas) into tok: its
 * length, 0 at the end of the file, -1 if longer than cap - 1. */
static int next_value(FILE *f, char *tok, size_t cap) {
  int ch;
  size_t n = 0;
  while ((ch = getc(f)) != EOF && (isspace(ch) || ch == ',')) {}
  while (ch != EOF && !isspace(ch) && ch != ',') {
    if (n + 1 >= cap) return -1;
    tok[n++] = (char)ch;
    ch = getc(f);
  }
  tok[n] = '\0';
  return (int)n;
}

static rf_status read_ascii(nrrd_ctx *c, FILE *f, rf_volume *v) {
  const int64_t *d = rf_volume_get_info(v)->dims;
  size_t n = (size_t)d[0] * (size_t)d[1] * (size_t)d[2];
  char tok[TOKEN_CAP], *end;
  for (size_t i = 0; i < n; i++) {
    int r = next_value(f, tok, sizeof tok);
    if (r == 0)
      return ERR(c, ferror(f) ? RF_EIO : RF_ETRUNC, "%s: ascii data ends after %zu of %zu values",
                 c->path, i, n);
    if (r < 0)
      return ERR(c, RF_EFORMAT, "%s: ascii value %zu is longer than %d characters", c->path, i,
                 TOKEN_CAP - 1);
    double x = strtod(tok, &end);
    if (end == tok || *end)
      return ERR(c, RF_EFORMAT, "%s: ascii value %zu '%.40s' is not a number", c->path, i, tok);
    if (!rf__stype_holds(c->h.stype, x))
      return ERR(c, RF_ERANGE, "%s: ascii value %zu '%.40s' does not fit type %s", c->path, i, tok,
                 rf__stype_name(c->h.stype));
    if (rf__store_value(v, i, x) != 0)
      return ERR(c, RF_ERANGE, "%s: ascii value %zu '%.40s' is outside the float32 range",
                 c->path, i, tok);
  }
  return RF_OK;
}

static int nrrd_probe(const char *path, const unsigned char *head, size_t n) {
  if (n >= 7 && memcmp(head, "NRRD000", 7) == 0) return RF__PROBE_MAGIC;
  if (rf__has_ext(path, ".nrrd") || rf__has_ext(path, ".nhdr")) return RF__PROBE_EXT;
  return RF__PROBE_NO;
}

/* Find the data (this file or the detached one) and check it is plausibly
 * all there, leaving the stream at the first voxel: gzip's byte skip counts
 * decompressed bytes, and the whole member is read at the end so its CRC is
 * checked. Ascii data is parsed whole into src->whole (its values are text,
 * not planes of bytes). */
static rf_status open_data_stream(nrrd_ctx *c, FILE *hdr, rf__slabsrc *src) {
  FILE *df = hdr;
  unsigned long long skipped;
  size_t want = 0;
  rf_status s;
  if (c->h.have_data_file && (s = open_data_file(c, &df)) != RF_OK) return s;
  if (df != hdr) src->data = df;
  if ((s = skip_lines(c, df)) != RF_OK) return s;
  s = rf__stream_init(&src->st, df, c->h.encoding == ENC_GZIP ? "gzip" : NULL, c->path,
                      c->errbuf, c->errlen);
  if (s != RF_OK) return s;
  src->have_stream = 1;
  if ((s = rf__check_stored(c->path, &src->st, &src->layout, &src->info, -1, &want)) != RF_OK)
    return s;
  if ((s = prepare(c, df, &src->st, want)) != RF_OK) return s;
  if (c->h.encoding == ENC_ASCII) {
    if ((s = rf__volume_alloc(&src->whole, &src->info, c->path, c->errbuf, c->errlen)) != RF_OK)
      return s;
    return read_ascii(c, df, src->whole);
  }
  if (c->h.encoding == ENC_GZIP && c->h.byte_skip > 0) {
    if ((s = rf__stream_skip(&src->st, (unsigned long long)c->h.byte_skip, &skipped)) != RF_OK)
      return s;
    if (skipped < (unsigned long long)c->h.byte_skip)
      return ERR(c, RF_ETRUNC, "%s: gzip data ends within the %lld skipped bytes", c->path,
                 c->h.byte_skip);
  }
  src->check_end = 1;
  return RF_OK;
}

static rf_status nrrd_open_stream(FILE *f, const char *path, const rf_read_hints *hints,
                                  rf__slabsrc *src, char *errbuf, size_t errlen) {
  nrrd_ctx *c = calloc(1, sizeof *c);
  rf_status s;
  (void)hints; /* NRRD says everything itself */
  if (!c) return rf__errf(errbuf, errlen, RF_ENOMEM, "%s: out of memory", path);
  c->path = path, c->errbuf = errbuf, c->errlen = errlen;
  if ((s = parse_header(c, f)) == RF_OK && (s = header_info(c, &src->info)) == RF_OK) {
    src->layout = c->layout;
    s = open_data_stream(c, f, src);
  }
  if (s != RF_OK) rf__slabsrc_close(src);
  free(c);
  return s;
}

static rf_status nrrd_read(FILE *f, const char *path, const rf_read_hints *hints, rf_volume **out,
                           char *errbuf, size_t errlen) {
  return rf__read_streamed(nrrd_open_stream, f, path, hints, out, errbuf, errlen);
}

const rf__reader rf__reader_nrrd = {"nrrd", nrrd_probe, nrrd_read, nrrd_open_stream};
