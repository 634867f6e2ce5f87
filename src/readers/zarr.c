/* Zarr v2 (.zarray) and v3 (zarr.json) arrays and OME-Zarr images. The
 * metadata is parsed here with jansson; every byte of compression goes
 * through its library: gzip and zlib (zlib), zstd (libzstd), blosc
 * (libblosc, optional). Codecs: v2 compressors zlib, gzip, zstd, blosc (no
 * filters); v3 transpose, bytes (endian), gzip, zstd, blosc. Anything else
 * (sharding_indexed, crc32c, ...) is refused by name. Both chunk-key
 * encodings; a missing chunk is the fill value, or an error without one.
 *
 * Axes: the last three are z, y, x (C order: x fastest). Leading axes (OME
 * t and c) are fixed at hints->time / hints->channel (0 by default). An
 * OME-Zarr group gives the level hints->level and its scale as spacing.
 *
 * Streaming: the planes of one z-row of chunks are decoded into a row
 * buffer (chunk depth x the plane), so memory is one row of chunks plus
 * one chunk's bytes, whatever the array's size.
 */
#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include <jansson.h>
#include <zlib.h>
#include <zstd.h>
#ifdef RF_HAVE_BLOSC
#include <blosc.h>
#endif

#include "readers/readers.h"
#include "rf_internal.h"

#define ZMAXD 5
#define META_MAX (16u << 20)

enum { C_NONE, C_GZIP, C_ZSTD, C_BLOSC };

typedef struct zarr {
  char *dir;   /* the array's directory */
  char *label; /* what was given, for messages */
  int v3, nd;
  int64_t shape[ZMAXD], chunk[ZMAXD], fixed[ZMAXD]; /* fixed: index of leading axes */
  int64_t stride[ZMAXD]; /* element strides of a decoded chunk, per logical axis */
  rf__stype st;
  int big;
  size_t isz;
  rf_dtype dt;
  int codec;
  char sep;
  int prefix_c; /* v3 default encoding: keys start "c" */
  int have_fill;
  double fill;
  int64_t row_cz; /* the chunk z index in row, or -1 */
  unsigned char *row, *raw, *dec; /* row == dec when a chunk is its row (row_is_dec) */
  size_t raw_n, file_cap;
  int64_t nx, ny, nz, cz;
} zarr;

static void zarr_free(void *p) {
  zarr *z = p;
  if (!z) return;
  if (z->row != z->dec) free(z->row);
  free(z->dir), free(z->label), free(z->raw), free(z->dec);
  free(z);
}

static char *join(const char *a, const char *b) {
  char *p = malloc(strlen(a) + strlen(b) + 2);
  if (p) sprintf(p, "%s/%s", a, b);
  return p;
}

/* A regular file's bytes, at most cap; RF_ENOENT if absent. Into a new
 * buffer (one byte more, a 0 after the bytes), or, if into is not NULL,
 * into it (cap bytes, nothing after). */
static rf_status slurp(const char *path, size_t cap, unsigned char *into, unsigned char **out,
                       size_t *n, char *errbuf, size_t errlen) {
  int fd;
  struct stat st;
  rf_status s = rf__open_fd_regular(path, &fd, errbuf, errlen);
  *out = NULL, *n = 0;
  if (s != RF_OK) return s;
  if (fstat(fd, &st) != 0 || (unsigned long long)st.st_size > cap) {
    close(fd);
    return rf__errf(errbuf, errlen, RF_EFORMAT, "%s: %lld bytes, more than the %zu it may hold", path,
                    (long long)st.st_size, cap);
  }
  unsigned char *b = into ? into : malloc((size_t)st.st_size + 1);
  if (!b) {
    close(fd);
    return rf__errf(errbuf, errlen, RF_ENOMEM, "%s: out of memory", path);
  }
  size_t got = 0;
  while (got < (size_t)st.st_size) {
    ssize_t r = read(fd, b + got, (size_t)st.st_size - got);
    if (r <= 0) break;
    got += (size_t)r;
  }
  close(fd);
  if (!into) b[got] = 0;
  *out = b, *n = got;
  return RF_OK;
}

static rf_status load_json(const char *path, json_t **j, char *errbuf, size_t errlen) {
  unsigned char *b;
  size_t n;
  json_error_t e;
  rf_status s = slurp(path, META_MAX, NULL, &b, &n, errbuf, errlen);
  if (s != RF_OK) return s;
  *j = json_loadb((const char *)b, n, JSON_REJECT_DUPLICATES, &e);
  free(b);
  if (!*j)
    return rf__errf(errbuf, errlen, RF_EFORMAT, "%s: bad JSON at line %d: %s", path, e.line, e.text);
  return RF_OK;
}

/* A JSON array of n positive integers. */
static int ints(json_t *a, int64_t *v, int max) {
  if (!json_is_array(a) || json_array_size(a) > (size_t)max || json_array_size(a) == 0) return -1;
  for (size_t i = 0; i < json_array_size(a); i++) {
    json_t *x = json_array_get(a, i);
    if (!json_is_integer(x) || json_integer_value(x) < 0) return -1;
    v[i] = json_integer_value(x);
  }
  return (int)json_array_size(a);
}

/* A fill value: a number, "NaN", "Infinity", "-Infinity"; null: none. */
static int fill_of(json_t *f, zarr *z) {
  if (!f || json_is_null(f)) return z->have_fill = 0, 0;
  z->have_fill = 1;
  if (json_is_number(f)) return z->fill = json_number_value(f), 0;
  if (json_is_boolean(f)) return z->fill = json_is_true(f), 0;
  const char *s = json_string_value(f);
  if (!s) return -1;
  if (!strcmp(s, "NaN")) z->fill = NAN;
  else if (!strcmp(s, "Infinity")) z->fill = INFINITY;
  else if (!strcmp(s, "-Infinity")) z->fill = -INFINITY;
  else return -1;
  return 0;
}

static rf__stype v3_type(const char *s) {
  static const struct { const char *n; rf__stype t; } m[] = {
      {"uint8", RF__ST_U8}, {"int8", RF__ST_S8}, {"uint16", RF__ST_U16}, {"int16", RF__ST_S16},
      {"uint32", RF__ST_U32}, {"int32", RF__ST_S32}, {"float32", RF__ST_F32}, {"float64", RF__ST_F64}};
  for (size_t i = 0; s && i < sizeof m / sizeof m[0]; i++)
    if (!strcmp(s, m[i].n)) return m[i].t;
  return 0;
}

static rf__stype v2_type(const char *s, int *big) {
  if (!s || strlen(s) != 3 || !strchr("<>|", s[0])) return 0;
  *big = s[0] == '>';
  int w = s[2] - '0';
  switch (s[1]) {
    case 'u': return w == 1 ? RF__ST_U8 : w == 2 ? RF__ST_U16 : w == 4 ? RF__ST_U32 : 0;
    case 'i': return w == 1 ? RF__ST_S8 : w == 2 ? RF__ST_S16 : w == 4 ? RF__ST_S32 : 0;
    case 'f': return w == 4 ? RF__ST_F32 : w == 8 ? RF__ST_F64 : 0;
    default: return 0;
  }
}

static int codec_id(const char *name) {
  if (!name) return -1;
  if (!strcmp(name, "gzip") || !strcmp(name, "zlib")) return C_GZIP;
  if (!strcmp(name, "zstd")) return C_ZSTD;
  if (!strcmp(name, "blosc")) return C_BLOSC;
  return -1;
}

#define BAD(...) do { r = rf__errf(errbuf, errlen, RF_EFORMAT, __VA_ARGS__); goto done; } while (0)

/* .zarray */
static rf_status parse_v2(zarr *z, json_t *j, const char *mp, int perm[ZMAXD], char *errbuf,
                          size_t errlen) {
  rf_status r = RF_OK;
  int64_t ch[ZMAXD];
  if (json_integer_value(json_object_get(j, "zarr_format")) != 2) BAD("%s: zarr_format is not 2", mp);
  z->nd = ints(json_object_get(j, "shape"), z->shape, ZMAXD);
  if (z->nd < 3) BAD("%s: shape must list 3 to %d sizes (z, y, x last)", mp, ZMAXD);
  if (ints(json_object_get(j, "chunks"), ch, ZMAXD) != z->nd) BAD("%s: chunks must list %d sizes", mp, z->nd);
  memcpy(z->chunk, ch, sizeof ch);
  const char *dt = json_string_value(json_object_get(j, "dtype"));
  if (!(z->st = v2_type(dt, &z->big)))
    return rf__errf(errbuf, errlen, RF_EDTYPE, "%s: unsupported dtype '%s'", mp, dt ? dt : "?");
  json_t *c = json_object_get(j, "compressor");
  if (c && !json_is_null(c)) {
    const char *id = json_string_value(json_object_get(c, "id"));
    if ((z->codec = codec_id(id)) < 0) BAD("%s: unsupported compressor '%s'", mp, id ? id : "?");
  }
  json_t *fl = json_object_get(j, "filters");
  if (fl && !json_is_null(fl) && json_array_size(fl) > 0) {
    const char *id = json_string_value(json_object_get(json_array_get(fl, 0), "id"));
    BAD("%s: unsupported filter '%s'", mp, id ? id : "?");
  }
  if (fill_of(json_object_get(j, "fill_value"), z) != 0) BAD("%s: bad fill_value", mp);
  const char *order = json_string_value(json_object_get(j, "order"));
  int f = order && !strcmp(order, "F");
  if (order && !f && strcmp(order, "C")) BAD("%s: order must be C or F", mp);
  for (int i = 0; i < z->nd; i++) perm[i] = f ? z->nd - 1 - i : i;
  const char *sep = json_string_value(json_object_get(j, "dimension_separator"));
  z->sep = sep && !strcmp(sep, "/") ? '/' : '.';
  if (sep && strcmp(sep, "/") && strcmp(sep, ".")) BAD("%s: bad dimension_separator '%s'", mp, sep);
done:
  return r;
}

/* zarr.json of an array */
static rf_status parse_v3(zarr *z, json_t *j, const char *mp, int perm[ZMAXD], char *errbuf,
                          size_t errlen) {
  rf_status r = RF_OK;
  z->v3 = 1;
  z->nd = ints(json_object_get(j, "shape"), z->shape, ZMAXD);
  if (z->nd < 3) BAD("%s: shape must list 3 to %d sizes (z, y, x last)", mp, ZMAXD);
  json_t *g = json_object_get(j, "chunk_grid");
  const char *gn = json_string_value(json_object_get(g, "name"));
  if (!gn || strcmp(gn, "regular")) BAD("%s: unsupported chunk grid '%s'", mp, gn ? gn : "?");
  if (ints(json_object_get(json_object_get(g, "configuration"), "chunk_shape"), z->chunk, ZMAXD) != z->nd)
    BAD("%s: chunk_shape must list %d sizes", mp, z->nd);
  const char *dt = json_string_value(json_object_get(j, "data_type"));
  if (!(z->st = v3_type(dt)))
    return rf__errf(errbuf, errlen, RF_EDTYPE, "%s: unsupported data_type '%s'", mp, dt ? dt : "?");
  json_t *k = json_object_get(j, "chunk_key_encoding");
  const char *kn = json_string_value(json_object_get(k, "name"));
  const char *sep = json_string_value(json_object_get(json_object_get(k, "configuration"), "separator"));
  if (!kn || !strcmp(kn, "default")) z->prefix_c = 1, z->sep = '/';
  else if (!strcmp(kn, "v2")) z->sep = '.';
  else BAD("%s: unsupported chunk_key_encoding '%s'", mp, kn);
  if (sep) {
    if (strcmp(sep, "/") && strcmp(sep, ".")) BAD("%s: bad chunk key separator '%s'", mp, sep);
    z->sep = sep[0];
  }
  if (fill_of(json_object_get(j, "fill_value"), z) != 0) BAD("%s: unsupported fill_value", mp);
  json_t *tr = json_object_get(j, "storage_transformers");
  if (json_array_size(tr) > 0) BAD("%s: storage transformers are not supported", mp);
  for (int i = 0; i < z->nd; i++) perm[i] = i;
  json_t *cs = json_object_get(j, "codecs");
  if (!json_is_array(cs) || json_array_size(cs) == 0) BAD("%s: no codecs", mp);
  int have_bytes = 0;
  for (size_t i = 0; i < json_array_size(cs); i++) {
    json_t *c = json_array_get(cs, i), *cfg = json_object_get(c, "configuration");
    const char *n = json_string_value(json_object_get(c, "name"));
    if (!n) BAD("%s: a codec without a name", mp);
    if (!strcmp(n, "transpose")) {
      json_t *o = json_object_get(cfg, "order");
      int64_t ord[ZMAXD];
      int seen = 0;
      if (have_bytes || ints(o, ord, ZMAXD) != z->nd) BAD("%s: bad transpose order", mp);
      for (int a = 0; a < z->nd; a++) {
        if (ord[a] >= z->nd || (seen & (1 << ord[a]))) BAD("%s: bad transpose order", mp);
        seen |= 1 << ord[a];
        perm[a] = (int)ord[a];
      }
    } else if (!strcmp(n, "bytes")) {
      const char *e = json_string_value(json_object_get(cfg, "endian"));
      z->big = e && !strcmp(e, "big");
      have_bytes = 1;
    } else if (codec_id(n) >= 0 && have_bytes && !z->codec) {
      z->codec = codec_id(n);
    } else {
      BAD("%s: unsupported codec '%s'", mp, n);
    }
  }
  if (!have_bytes) BAD("%s: no bytes codec", mp);
done:
  return r;
}

/* The OME-Zarr level: the array's directory and the spacing. */
static rf_status ome_level(const char *dir, json_t *attrs, const rf_read_hints *hints, char **adir,
                           double sp[3], json_t **axes, char *errbuf, size_t errlen) {
  rf_status r = RF_OK;
  json_t *ms = json_object_get(attrs, "multiscales");
  if (!ms && json_object_get(attrs, "ome")) ms = json_object_get(json_object_get(attrs, "ome"), "multiscales");
  json_t *m = json_array_get(ms, 0);
  json_t *ds = json_object_get(m, "datasets");
  int level = hints ? hints->level : 0;
  if (!json_is_array(ds) || json_array_size(ds) == 0)
    BAD("%s: a Zarr group without multiscales datasets (give an array's directory)", dir);
  if (level < 0 || (size_t)level >= json_array_size(ds))
    return rf__errf(errbuf, errlen, RF_ERANGE, "%s: --level=%d, but the multiscales have %zu levels (0..%zu)",
                    dir, level, json_array_size(ds), json_array_size(ds) - 1);
  json_t *d = json_array_get(ds, (size_t)level);
  const char *p = json_string_value(json_object_get(d, "path"));
  if (!p || !*p || strstr(p, "..")) BAD("%s: level %d has no path", dir, level);
  *axes = json_object_get(m, "axes");
  for (int a = 0; a < 3; a++) sp[a] = 1;
  json_t *lists[2] = {json_object_get(d, "coordinateTransformations"),
                      json_object_get(m, "coordinateTransformations")};
  for (int l = 0; l < 2; l++)
    for (size_t i = 0; i < json_array_size(lists[l]); i++) {
      json_t *t = json_array_get(lists[l], i);
      const char *ty = json_string_value(json_object_get(t, "type"));
      json_t *sc = json_object_get(t, "scale");
      if (!ty || strcmp(ty, "scale") || !json_is_array(sc)) continue;
      size_t n = json_array_size(sc);
      if (n < 3) BAD("%s: a scale of %zu values", dir, n);
      for (int a = 0; a < 3; a++) {
        double v = json_number_value(json_array_get(sc, n - 1 - a));
        if (!(v > 0) || !isfinite(v)) return rf__errf(errbuf, errlen, RF_ERANGE, "%s: level %d: bad scale", dir, level);
        sp[a] *= v;
      }
    }
  if (!(*adir = join(dir, p))) return rf__errf(errbuf, errlen, RF_ENOMEM, "%s: out of memory", dir);
done:
  return r;
}

static rf_status decode_chunk(zarr *z, const int64_t *ci, int *missing, char *errbuf, size_t errlen);

/* A decoded chunk's x runs are copied as they are (stored type = output type). */
static int direct_copy(const zarr *z) {
  rf__layout l = {z->st, 0, 0, 1, 0};
  return z->stride[z->nd - 1] == 1 && rf__layout_dtype(&l) == z->dt &&
         z->isz == rf_dtype_size(z->dt) &&
         (z->st == RF__ST_U8 || z->st == RF__ST_U16 || z->st == RF__ST_S16 || z->st == RF__ST_F32);
}

/* A chunk is a whole row in the row's own layout (three axes, the chunk
 * exactly the plane, x then y fastest, copied as it is): then the row is
 * the decoded chunk itself, and no second copy of the planes is made. */
static int row_is_dec(const zarr *z) {
  return z->nd == 3 && z->chunk[1] == z->ny && z->chunk[2] == z->nx && z->stride[2] == 1 &&
         z->stride[1] == z->nx && z->stride[0] == z->nx * z->ny && direct_copy(z);
}

/* Load the z-row of chunks cz into z->row. */
static rf_status load_row(zarr *z, int64_t cz, char *errbuf, size_t errlen) {
  int nd = z->nd;
  int64_t ci[ZMAXD];
  size_t osz = rf_dtype_size(z->dt);
  int64_t z0 = cz * z->chunk[nd - 3], zn = z->nz - z0 < z->chunk[nd - 3] ? z->nz - z0 : z->chunk[nd - 3];
  for (int a = 0; a < nd - 3; a++) ci[a] = z->fixed[a] / z->chunk[a];
  ci[nd - 3] = cz;
  int64_t local0 = 0; /* the fixed axes' offset inside a chunk */
  for (int a = 0; a < nd - 3; a++) local0 += (z->fixed[a] % z->chunk[a]) * z->stride[a];
  z->row_cz = -1; /* a failure leaves no row (with row == dec, not the old one either) */
  for (int64_t cy = 0; cy * z->chunk[nd - 2] < z->ny; cy++)
    for (int64_t cx = 0; cx * z->chunk[nd - 1] < z->nx; cx++) {
      int missing = 0;
      ci[nd - 2] = cy, ci[nd - 1] = cx;
      rf_status s = decode_chunk(z, ci, &missing, errbuf, errlen);
      if (s != RF_OK) return s;
      if (!missing && z->row == z->dec) continue; /* decoded in place */
      int64_t y0 = cy * z->chunk[nd - 2], x0 = cx * z->chunk[nd - 1];
      int64_t yn = z->ny - y0 < z->chunk[nd - 2] ? z->ny - y0 : z->chunk[nd - 2];
      int64_t xn = z->nx - x0 < z->chunk[nd - 1] ? z->nx - x0 : z->chunk[nd - 1];
      for (int64_t k = 0; k < zn; k++)
        for (int64_t j = 0; j < yn; j++) {
          size_t o = (size_t)((k * z->ny + y0 + j) * z->nx + x0);
          if (missing) {
            for (int64_t i = 0; i < xn; i++)
              if (rf__store_value_to(z->dt, z->row, o + (size_t)i, z->fill) != 0)
                return rf__errf(errbuf, errlen, RF_ERANGE, "%s: fill value %g does not fit float32", z->label, z->fill);
            continue;
          }
          int64_t e = local0 + k * z->stride[nd - 3] + j * z->stride[nd - 2];
          int64_t sx = z->stride[nd - 1];
          const unsigned char *src = z->dec + (size_t)e * z->isz;
          if (direct_copy(z)) {
            memcpy(z->row + o * osz, src, (size_t)xn * osz);
            continue;
          }
          for (int64_t i = 0; i < xn; i++) {
            const unsigned char *p = src + (size_t)(i * sx) * z->isz;
            double x;
            switch (z->st) {
              case RF__ST_U8: x = *p; break;
              case RF__ST_S8: x = *(const int8_t *)p; break;
              case RF__ST_U16: { uint16_t v; memcpy(&v, p, 2); x = v; break; }
              case RF__ST_S16: { int16_t v; memcpy(&v, p, 2); x = v; break; }
              case RF__ST_U32: { uint32_t v; memcpy(&v, p, 4); x = v; break; }
              case RF__ST_S32: { int32_t v; memcpy(&v, p, 4); x = v; break; }
              case RF__ST_F32: { float v; memcpy(&v, p, 4); x = v; break; }
              default: { double v; memcpy(&v, p, 8); x = v; break; }
            }
            if (rf__store_value_to(z->dt, z->row, o + (size_t)i, x) != 0)
              return rf__errf(errbuf, errlen, RF_ERANGE, "%s: value %g does not fit float32", z->label, x);
          }
        }
    }
  z->row_cz = cz;
  return RF_OK;
}

static rf_status decode_chunk(zarr *z, const int64_t *ci, int *missing, char *errbuf, size_t errlen) {
  char key[256], *p = key;
  int nd = z->nd;
  if (z->prefix_c) p += sprintf(p, "c%c", z->sep);
  for (int a = 0; a < nd; a++) {
    if (a) *p++ = z->sep;
    p += sprintf(p, "%lld", (long long)ci[a]);
  }
  char *path = join(z->dir, key);
  unsigned char *b = NULL;
  size_t n = 0;
  char eb[8];
  if (!path) return rf__errf(errbuf, errlen, RF_ENOMEM, "%s: out of memory", z->label);
  /* Uncompressed, the file is the decoded chunk: read straight into dec. */
  unsigned char *into = z->codec == C_NONE ? z->dec : NULL;
  rf_status s = slurp(path, z->file_cap, into, &b, &n, eb, sizeof eb);
  *missing = 0;
  if (s == RF_ENOENT) {
    free(path);
    if (!z->have_fill)
      return rf__errf(errbuf, errlen, RF_ETRUNC, "%s: chunk %s is missing and the array has no fill value",
                      z->label, key);
    *missing = 1;
    return RF_OK;
  }
  if (s != RF_OK) {
    s = s == RF_EFORMAT ? rf__errf(errbuf, errlen, RF_ECORRUPT, "%s: chunk %s is larger than its codecs can produce", z->label, key)
                        : rf__errf(errbuf, errlen, s, "%s: chunk %s cannot be read", z->label, key);
    free(path);
    return s;
  }
  free(path);
  size_t want = z->raw_n, got = 0;
  const char *what = NULL;
  switch (z->codec) {
    case C_NONE:
      if (n == want) got = n; /* already in dec */
      what = "uncompressed";
      break;
    case C_GZIP: {
      z_stream zs;
      memset(&zs, 0, sizeof zs);
      what = "gzip/zlib";
      if (inflateInit2(&zs, 15 + 32) != Z_OK) break;
      zs.next_in = b, zs.avail_in = (uInt)n, zs.next_out = z->dec, zs.avail_out = (uInt)want;
      int r = inflate(&zs, Z_FINISH);
      if (r == Z_STREAM_END) got = want - zs.avail_out;
      else got = (size_t)-1;
      inflateEnd(&zs);
      break;
    }
    case C_ZSTD: {
      what = "zstd";
      size_t r = ZSTD_decompress(z->dec, want, b, n);
      got = ZSTD_isError(r) ? (size_t)-1 : r;
      break;
    }
    case C_BLOSC: {
      what = "blosc";
#ifdef RF_HAVE_BLOSC
      size_t nb = 0;
      if (blosc_cbuffer_validate(b, n, &nb) != 0 || nb != want) {
        got = (size_t)-1;
        break;
      }
      int r = blosc_decompress_ctx(b, z->dec, want, 1);
      got = r < 0 ? (size_t)-1 : (size_t)r;
#else
      if (b != into) free(b);
      return rf__errf(errbuf, errlen, RF_EFORMAT,
                      "%s: blosc: this build of RayFront has no blosc codec (built without libblosc)", z->label);
#endif
      break;
    }
  }
  if (b != into) free(b);
  if (got != want)
    return rf__errf(errbuf, errlen, RF_ECORRUPT, "%s: chunk %s: bad %s data (want %zu bytes)", z->label, key,
                    what, want);
  if (z->isz > 1 && z->big == rf__host_little()) rf__swap_bytes(z->dec, want / z->isz, z->isz);
  return RF_OK;
}

static rf_status zarr_read(void *p, int64_t z0, int64_t nz, void *planes, char *errbuf, size_t errlen) {
  zarr *z = p;
  size_t plane = (size_t)z->nx * (size_t)z->ny * rf_dtype_size(z->dt);
  int64_t cd = z->chunk[z->nd - 3];
  for (int64_t k = 0; k < nz; k++) {
    int64_t zz = z0 + k, cz = zz / cd;
    if (cz != z->row_cz) {
      rf_status s = load_row(z, cz, errbuf, errlen);
      if (s != RF_OK) return s;
    }
    memcpy((unsigned char *)planes + plane * (size_t)k, z->row + plane * (size_t)(zz - cz * cd), plane);
  }
  return RF_OK;
}

static int is_file(const char *dir, const char *name) {
  char *p = join(dir, name);
  struct stat st;
  int yes = p && stat(p, &st) == 0 && S_ISREG(st.st_mode);
  free(p);
  return yes;
}

rf_status rf__zarr_open(const char *path, const rf_read_hints *hints, rf__slabsrc *src,
                        char *errbuf, size_t errlen) {
  zarr *z = calloc(1, sizeof *z);
  json_t *j = NULL, *attrs = NULL, *axes = NULL;
  char *mp = NULL, *adir = NULL;
  rf_status r = RF_OK;
  double sp[3] = {1, 1, 1};
  int ome = 0, perm[ZMAXD];
  if (!z || !(z->label = strdup(path))) {
    zarr_free(z);
    return rf__errf(errbuf, errlen, RF_ENOMEM, "%s: out of memory", path);
  }
  /* An OME-Zarr group: its attributes pick the array. */
  if (is_file(path, "zarr.json")) {
    mp = join(path, "zarr.json");
    if (!mp || (r = load_json(mp, &j, errbuf, errlen)) != RF_OK) goto done;
    const char *nt = json_string_value(json_object_get(j, "node_type"));
    if (nt && !strcmp(nt, "group")) {
      if ((r = ome_level(path, json_object_get(j, "attributes"), hints, &adir, sp, &axes, errbuf, errlen)) != RF_OK)
        goto done;
      attrs = j, j = NULL, ome = 1;
    }
  } else if (!is_file(path, ".zarray")) {
    mp = join(path, ".zattrs");
    if (!mp || (r = load_json(mp, &attrs, errbuf, errlen)) != RF_OK) {
      if (r == RF_ENOENT) r = rf__errf(errbuf, errlen, RF_EFORMAT, "%s: a Zarr group without multiscales (give an array's directory)", path);
      goto done;
    }
    if ((r = ome_level(path, attrs, hints, &adir, sp, &axes, errbuf, errlen)) != RF_OK) goto done;
    ome = 1;
  }
  if (!adir && !(adir = strdup(path))) goto nomem;
  z->dir = adir, adir = NULL;
  if (!j) {
    free(mp);
    mp = join(z->dir, is_file(z->dir, "zarr.json") ? "zarr.json" : ".zarray");
    if (!mp) goto nomem;
    if ((r = load_json(mp, &j, errbuf, errlen)) != RF_OK) goto done;
  }
  if (!json_is_object(j)) BAD("%s: not a JSON object", mp);
  if (rf__has_ext(mp, "zarr.json")) {
    const char *nt = json_string_value(json_object_get(j, "node_type"));
    if (!nt || strcmp(nt, "array")) BAD("%s: node_type is not array", mp);
    if (json_integer_value(json_object_get(j, "zarr_format")) != 3) BAD("%s: zarr_format is not 3", mp);
    r = parse_v3(z, j, mp, perm, errbuf, errlen);
    if (!axes) axes = json_object_get(j, "dimension_names");
  } else {
    r = parse_v2(z, j, mp, perm, errbuf, errlen);
  }
  if (r != RF_OK) goto done;
  if (!ome && hints && hints->have_spacing) memcpy(sp, hints->spacing, sizeof sp);
  int nd = z->nd;
  z->isz = rf__stype_size(z->st);
  rf__layout l = {z->st, 0, 0, 1, 0};
  z->dt = rf__layout_dtype(&l);
  /* leading axes: t and c from the hints, others at 0 */
  for (int a = 0; a < nd; a++) {
    if (z->shape[a] < 1 || z->chunk[a] < 1) {
      r = rf__errf(errbuf, errlen, RF_ERANGE, "%s: a size or chunk of 0", mp);
      goto done;
    }
  }
  int have_t = 0, have_c = 0;
  for (int a = 0; a < nd - 3; a++) {
    json_t *ax = json_array_get(axes, (size_t)a);
    const char *n = json_is_string(ax) ? json_string_value(ax) : json_string_value(json_object_get(ax, "name"));
    int64_t want = 0;
    const char *opt = NULL;
    if (n && !strcmp(n, "t")) want = hints ? hints->time : 0, opt = "time", have_t = 1;
    else if (n && !strcmp(n, "c")) want = hints ? hints->channel : 0, opt = "channel", have_c = 1;
    if (want < 0 || want >= z->shape[a]) {
      r = rf__errf(errbuf, errlen, RF_ERANGE, "%s: --%s=%lld, but axis %s has %lld", path, opt ? opt : "?",
                   (long long)want, n ? n : "?", (long long)z->shape[a]);
      goto done;
    }
    z->fixed[a] = want;
  }
  if (hints && ((hints->channel && !have_c) || (hints->time && !have_t))) {
    int ch = hints->channel && !have_c;
    r = rf__errf(errbuf, errlen, RF_ERANGE, "%s: --%s=%d, but the array has no axis %s", path,
                 ch ? "channel" : "time", (int)(ch ? hints->channel : hints->time), ch ? "c" : "t");
    goto done;
  }
  z->nx = z->shape[nd - 1], z->ny = z->shape[nd - 2], z->nz = z->shape[nd - 3];
  src->info.dims[0] = z->nx, src->info.dims[1] = z->ny, src->info.dims[2] = z->nz;
  memcpy(src->info.spacing, sp, sizeof sp);
  src->info.dtype = z->dt;
  double celems = 1;
  for (int a = 0; a < nd; a++) celems *= (double)z->chunk[a];
  if ((r = rf_volume_info_check(&src->info)) != RF_OK || celems * (double)z->isz > (double)((size_t)1 << 31)) {
    r = rf__errf(errbuf, errlen, r ? r : RF_EOVERFLOW, "%s: the array or its chunks are too large", mp);
    goto done;
  }
  /* strides of a decoded chunk: stored C order over the axes perm[0..nd-1] */
  int64_t s = 1;
  for (int a = nd - 1; a >= 0; a--) z->stride[perm[a]] = s, s *= z->chunk[perm[a]];
  z->raw_n = (size_t)celems * z->isz;
  z->file_cap = z->codec ? z->raw_n + z->raw_n / 2 + 65536 : z->raw_n;
  size_t rowb = (size_t)z->chunk[nd - 3] * (size_t)z->nx * (size_t)z->ny * rf_dtype_size(z->dt);
  if (z->chunk[nd - 3] > z->nz) rowb = (size_t)z->nz * (size_t)z->nx * (size_t)z->ny * rf_dtype_size(z->dt);
  if (!(z->dec = malloc(z->raw_n))) goto nomem;
  z->row = row_is_dec(z) ? z->dec : malloc(rowb);
  if (!z->row) goto nomem;
  z->row_cz = -1;
  src->own = z, src->own_read = zarr_read, src->own_close = zarr_free, src->ct_used = 1;
  z = NULL;
  goto done;
nomem:
  r = rf__errf(errbuf, errlen, RF_ENOMEM, "%s: out of memory", path);
done:
  json_decref(j);
  json_decref(attrs);
  free(mp), free(adir);
  zarr_free(z);
  return r;
}
