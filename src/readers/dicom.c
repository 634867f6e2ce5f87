/* DICOM series through GDCM (dicom_gdcm.cpp): a directory of single-frame
 * slices. The files with the DICM magic at offset 128 are read up to their
 * pixel data and grouped by SeriesInstanceUID; one series is read (the only
 * one, or the one hints->series names; several without a choice are
 * refused, listed). Axes: column = x, row = y, z = the slice index in
 * ascending position along the slice normal (row direction x column
 * direction of ImageOrientationPatient), whatever the file names or the
 * InstanceNumbers say. Spacing: PixelSpacing (between columns = x, between
 * rows = y), z from the positions (ImagePositionPatient along the normal),
 * which must be evenly spaced. Values: stored value * RescaleSlope +
 * RescaleIntercept per slice; int16 if every value of the series is an
 * integer that fits, else float32 (docs/formats.md, "DICOM series").
 *
 * Memory: the headers of the series, then one slice decoded at a time into
 * one plane of doubles, whatever the series' size.
 */
#define _GNU_SOURCE 1 /* dladdr */
#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "readers/readers.h"
#include "rf_internal.h"

#ifndef RF_HAVE_DICOM

RF__NO_READER(rf__dicom_open, "DICOM", "GDCM")

#else

#include <dlfcn.h>
#include <pthread.h>

#include "readers/dicom_gdcm.h"

/* GDCM lives in a module of its own (librayfront-dicom.so, the shim
 * dicom_gdcm.cpp linked with GDCM), loaded on the first DICOM directory:
 * GDCM's dictionaries are built when its libraries load, which would cost
 * every process about 11 MB and its start-up time. Where it is looked for,
 * in order: $RF_DICOM_MODULE; beside the object this code is linked into
 * (the shared library, the tool or the Python extension) and in its
 * rayfront/ subdirectory (the install layout); the build tree; the install
 * prefix. */
typedef int (*rf__dcm_header_fn)(const char *, rf__dcm_header *, char *, size_t);
typedef int (*rf__dcm_pixels_fn)(const char *, const rf__dcm_header *, double *, char *, size_t);
static pthread_once_t dcm_once = PTHREAD_ONCE_INIT;
static rf__dcm_header_fn dcm_header;
static rf__dcm_pixels_fn dcm_pixels;
static char dcm_error[512];

#define RF__DCM_MODULE "librayfront-dicom.so"

static int dcm_try(const char *path) {
  void *h = dlopen(path, RTLD_NOW | RTLD_LOCAL);
  if (!h) {
    const char *e = dlerror();
    snprintf(dcm_error, sizeof dcm_error, "%s", e ? e : path);
    return 0;
  }
  rf__dcm_header_fn fh;
  rf__dcm_pixels_fn fp;
  *(void **)&fh = dlsym(h, "rf__dcm_read_header");
  *(void **)&fp = dlsym(h, "rf__dcm_read_pixels");
  if (!fh || !fp) {
    snprintf(dcm_error, sizeof dcm_error, "%s: not RayFront's DICOM module", path);
    dlclose(h);
    return 0;
  }
  dcm_header = fh;
  dcm_pixels = fp;
  return 1;
}

static void dcm_load(void) {
  const char *env = getenv("RF_DICOM_MODULE");
  if (env && *env) {
    dcm_try(env);
    return;
  }
  char path[4096];
  Dl_info info;
  if (dladdr((void *)&dcm_try, &info) && info.dli_fname) {
    const char *slash = strrchr(info.dli_fname, '/');
    int dl = slash ? (int)(slash - info.dli_fname) : 1;
    const char *dir = slash ? info.dli_fname : ".";
    snprintf(path, sizeof path, "%.*s/" RF__DCM_MODULE, dl, dir);
    if (dcm_try(path)) return;
    snprintf(path, sizeof path, "%.*s/rayfront/" RF__DCM_MODULE, dl, dir);
    if (dcm_try(path)) return;
  }
#ifdef RF_DICOM_MODULE_BUILD
  if (dcm_try(RF_DICOM_MODULE_BUILD)) return;
#endif
#ifdef RF_DICOM_MODULE_INSTALL
  if (dcm_try(RF_DICOM_MODULE_INSTALL)) return;
#endif
}

/* 1 when the module is loaded; else 0 with the reason in why. */
static int dcm_ready(char *why, size_t whylen) {
  pthread_once(&dcm_once, dcm_load);
  if (dcm_header) return 1;
  snprintf(why, whylen, "DICOM support could not be loaded (" RF__DCM_MODULE ": %s)",
           dcm_error[0] ? dcm_error : "not found");
  return 0;
}

typedef struct dslice {
  char *file;
  rf__dcm_header h;
  uint64_t pix_off, pix_len; /* native pixel data (see read_pixels) */
  int pix_big;
  double pos; /* along the normal */
} dslice;

typedef struct dsrc {
  const char *dir;
  dslice *s;  /* the chosen series, sorted by position */
  size_t n;
  rf_dtype dtype;
  double *tmp; /* one plane of stored values */
} dsrc;

static void dsrc_free(void *p) {
  dsrc *d = p;
  if (!d) return;
  for (size_t i = 0; i < d->n; i++) free(d->s[i].file);
  free(d->s);
  free(d->tmp);
  free(d);
}

/* 1 if path is a regular file starting (at 128) with DICM; never blocks. */
static int dicm_file(const char *path) {
  unsigned char h[132];
  struct stat st;
  int fd = open(path, O_RDONLY | O_NONBLOCK | O_CLOEXEC);
  if (fd < 0) return 0;
  int yes = fstat(fd, &st) == 0 && S_ISREG(st.st_mode) && pread(fd, h, sizeof h, 0) == (ssize_t)sizeof h &&
            !memcmp(h + 128, "DICM", 4);
  close(fd);
  return yes;
}

/* ---- framing: every element's bytes are in the file ----------------------
 * GDCM (Debian's build keeps its assertions) aborts the process on a file
 * that ends inside an element or whose lengths point past its end. So before
 * GDCM sees a file, its element framing is walked here: the file meta group
 * (explicit VR little endian), then the data set in the transfer syntax's
 * encoding (implicit or explicit VR, either byte order), sequences and items
 * of defined or undefined length, encapsulated pixel data's fragments. Only
 * tags, VRs and lengths are read; what the values mean is GDCM's. */

typedef struct frame {
  int fd;
  uint64_t size;
  int implicit, big;
  char ts[72];
  uint64_t meta_end; /* where the group length says the meta group ends, or 0 */
  uint64_t pix_off, pix_len; /* native Pixel Data's value (pix_len 0: none found) */
  const char *why;
} frame;

static int get(frame *f, uint64_t at, void *b, size_t n) {
  if (at > f->size || n > f->size - at) return -1;
  return pread(f->fd, b, n, (off_t)at) == (ssize_t)n ? 0 : -1;
}

static uint32_t u16(const unsigned char *p, int big) { return big ? (uint32_t)p[0] << 8 | p[1] : (uint32_t)p[1] << 8 | p[0]; }
static uint32_t u32(const unsigned char *p, int big) {
  return big ? (uint32_t)p[0] << 24 | (uint32_t)p[1] << 16 | (uint32_t)p[2] << 8 | p[3]
             : (uint32_t)p[3] << 24 | (uint32_t)p[2] << 16 | (uint32_t)p[1] << 8 | p[0];
}

/* VRs with a 4-byte length in explicit VR encodings. */
static int long_vr(const unsigned char *vr) {
  static const char *const v[] = {"OB", "OD", "OF", "OL", "OV", "OW", "SQ", "SV", "UC", "UN", "UR", "UT", "UV"};
  for (size_t i = 0; i < sizeof v / sizeof v[0]; i++)
    if (vr[0] == v[i][0] && vr[1] == v[i][1]) return 1;
  return 0;
}

/* One of the VRs of the standard. */
static int known_vr(const unsigned char *vr) {
  static const char all[] = "AEASATCSDADSDTFLFDISLOLTOBODOFOLOVOWPNSHSLSQSSSTSVTMUCUIULUNURUSUTUV";
  for (size_t i = 0; i + 1 < sizeof all; i += 2)
    if (vr[0] == all[i] && vr[1] == all[i + 1]) return 1;
  return 0;
}

/* The elements the file meta group may hold (PS3.10 7.1). */
static int meta_element(uint32_t e) {
  static const uint32_t v[] = {0x0000, 0x0001, 0x0002, 0x0003, 0x0010, 0x0012, 0x0013, 0x0016, 0x0100, 0x0102};
  for (size_t i = 0; i < sizeof v / sizeof v[0]; i++)
    if (e == v[i]) return 1;
  return 0;
}

#define FRAME_FAIL(msg) return (f->why = (msg), -1)

static int walk(frame *f, uint64_t *pos, uint64_t end, int undefined, int depth, int meta);

/* The items of a sequence (or the fragments of encapsulated pixel data) from
 * *pos: up to end for a defined length, else to the sequence delimiter. */
static int walk_items(frame *f, uint64_t *pos, uint64_t end, int undefined, int depth, int fragments) {
  unsigned char b[8];
  while (undefined || *pos < end) {
    if (get(f, *pos, b, 8) != 0) FRAME_FAIL("the file ends inside a sequence");
    uint32_t g = u16(b, f->big), e = u16(b + 2, f->big), len = u32(b + 4, f->big);
    *pos += 8;
    if (g == 0xfffe && e == 0xe0dd) {
      if (!undefined) FRAME_FAIL("a sequence delimiter in a sequence of defined length");
      return 0;
    }
    if (g != 0xfffe || e != 0xe000) FRAME_FAIL("a sequence holds something other than items");
    if (len == 0xffffffffu) {
      if (fragments) FRAME_FAIL("a pixel data fragment of undefined length");
      if (walk(f, pos, f->size, 1, depth + 1, 0) != 0) return -1;
    } else {
      if (len > end - *pos || (undefined && len > f->size - *pos)) FRAME_FAIL("an item runs past its end");
      uint64_t ie = *pos + len;
      if (fragments) *pos = ie; /* compressed bytes, GDCM's to decode */
      else if (walk(f, pos, ie, 0, depth + 1, 0) != 0) return -1;
    }
  }
  if (*pos != end) FRAME_FAIL("a sequence's items overrun it");
  return 0;
}

/* The elements of a data set from *pos to end (or to an item delimiter if
 * undefined); meta: the file meta group only (stops at another group). */
static int walk(frame *f, uint64_t *pos, uint64_t end, int undefined, int depth, int meta) {
  unsigned char b[12];
  if (depth > 16) FRAME_FAIL("sequences nested deeper than 16");
  while (undefined || *pos < end) {
    int big = meta ? 0 : f->big, implicit = meta ? 0 : f->implicit;
    if (get(f, *pos, b, 8) != 0) FRAME_FAIL(undefined ? "the file ends inside an item" : "the file ends inside an element");
    uint32_t g = u16(b, big), e = u16(b + 2, big), len;
    if (meta && g != 0x0002) return 0;
    if (meta && !meta_element(e)) FRAME_FAIL("an element the file meta information cannot hold");
    if (!implicit && !(g == 0xfffe && (e == 0xe00d || e == 0xe000 || e == 0xe0dd)) && !known_vr(b + 4))
      FRAME_FAIL("an element without a VR");
    if (g == 0xfffe && e == 0xe00d) {
      if (!undefined) FRAME_FAIL("an item delimiter outside an item");
      *pos += 8;
      return 0;
    }
    int sq = 0, encapsulated = 0;
    if (implicit) {
      len = u32(b + 4, big);
      *pos += 8;
      sq = len == 0xffffffffu; /* undefined length: a sequence, or encapsulated pixels */
      encapsulated = sq && g == 0x7fe0 && e == 0x0010;
    } else if (long_vr(b + 4)) {
      if (get(f, *pos + 8, b + 8, 4) != 0) FRAME_FAIL("the file ends inside an element's header");
      if (b[6] || b[7]) FRAME_FAIL("an element's reserved bytes are not zero");
      len = u32(b + 8, big);
      *pos += 12;
      sq = b[4] == 'S' && b[5] == 'Q';
      encapsulated = len == 0xffffffffu && g == 0x7fe0 && e == 0x0010;
      if (len == 0xffffffffu && !sq && !encapsulated && !(b[4] == 'U' && b[5] == 'N'))
        FRAME_FAIL("an undefined length on an element that is no sequence");
      if (len == 0xffffffffu && b[4] == 'U' && b[5] == 'N') sq = 1;
    } else {
      len = u16(b + 6, big);
      *pos += 8;
    }
    if (sq || encapsulated) {
      int und = len == 0xffffffffu;
      if (!und && len > f->size - *pos) FRAME_FAIL("a sequence runs past the end of the file");
      uint64_t se = und ? f->size : *pos + len;
      if (walk_items(f, pos, se, und, depth, encapsulated) != 0) return -1;
      continue;
    }
    if (len == 0xffffffffu) FRAME_FAIL("an undefined length on an element that is no sequence");
    if (len > f->size - *pos || (!undefined && len > end - *pos)) FRAME_FAIL("an element's value runs past the end");
    if (meta && e == 0x0000) {
      unsigned char v[4];
      if (len != 4 || get(f, *pos, v, 4) != 0) FRAME_FAIL("a bad FileMetaInformationGroupLength");
      f->meta_end = *pos + 4 + u32(v, 0);
    }
    if (meta && g == 0x0002 && e == 0x0010) {
      size_t n = len < sizeof f->ts - 1 ? len : sizeof f->ts - 1;
      if (get(f, *pos, f->ts, n) != 0) FRAME_FAIL("the file ends inside an element");
      f->ts[n] = '\0';
      while (n && (f->ts[n - 1] == ' ' || f->ts[n - 1] == '\0')) f->ts[--n] = '\0';
    }
    if (!meta && depth == 0 && g == 0x7fe0 && e == 0x0010) f->pix_off = *pos, f->pix_len = len;
    *pos += len;
  }
  if (*pos != end) FRAME_FAIL("an element runs past its data set");
  return 0;
}

/* Where a file's native (uncompressed, not deflated) pixel data lies. */
typedef struct pixloc {
  uint64_t off, len;
  int big;
} pixloc;

/* 0 if the file at path is framed soundly (and *px where its native pixel
 * data lies, len 0 if none); else -1 with *why. */
static int dicom_framed(const char *path, pixloc *px, const char **why) {
  frame fr = {0};
  frame *f = &fr;
  struct stat st;
  int r = -1;
  *why = "cannot open it";
  memset(px, 0, sizeof *px);
  if ((f->fd = open(path, O_RDONLY | O_NONBLOCK | O_CLOEXEC)) < 0) return -1;
  if (fstat(f->fd, &st) != 0 || !S_ISREG(st.st_mode)) goto done;
  f->size = (uint64_t)st.st_size;
  uint64_t pos = 132;
  f->why = "no file meta information after the DICM magic";
  if (walk(f, &pos, f->size, 0, 0, 1) != 0 || pos == 132) goto fail;
  f->why = "the file meta information is not as long as its group length says";
  if (f->meta_end && pos != f->meta_end) goto fail;
  f->why = "no data set after the file meta information";
  if (pos >= f->size) goto fail;
  if (!strcmp(f->ts, "1.2.840.10008.1.2")) f->implicit = 1;
  else if (!strcmp(f->ts, "1.2.840.10008.1.2.2")) f->big = 1;
  else if (!strcmp(f->ts, "1.2.840.10008.1.2.1.99")) { r = 0; goto done; } /* deflated: GDCM inflates */
  else if (!f->ts[0]) { f->why = "no TransferSyntaxUID"; goto fail; }
  if (walk(f, &pos, f->size, 0, 0, 0) != 0) goto fail;
  px->off = f->pix_off, px->len = f->pix_len, px->big = f->big;
  r = 0;
  goto done;
fail:
  *why = f->why;
done:
  close(f->fd);
  return r;
}

static long long file_size(const char *path) {
  struct stat st;
  return stat(path, &st) == 0 ? (long long)st.st_size : -1;
}

/* A value that is an integer in int16's range. */
static int int16_value(double v) { return v == floor(v) && v >= -32768 && v <= 32767; }

/* One slice's stored values into out (rows x cols). Native pixel data is
 * read here from where the framing walk found it: its bytes are the values,
 * and GDCM's image reader, which asserts on some oddly filled headers, is
 * kept for what needs decoding (deflated or encapsulated data). */
static int read_pixels(const dslice *sl, double *out, char *why, size_t whylen) {
  const rf__dcm_header *h = &sl->h;
  if (h->packing != 0) return dcm_pixels(sl->file, h, out, why, whylen);
  size_t n = (size_t)h->rows * h->cols, w = h->bits_alloc / 8, bytes = n * w;
  if (sl->pix_len < bytes) {
    snprintf(why, whylen, "its Pixel Data holds %llu bytes, %ux%u %u-bit pixels need %zu",
             (unsigned long long)sl->pix_len, h->cols, h->rows, h->bits_alloc, bytes);
    return -1;
  }
  int fd = -1;
  char e[8];
  if (rf__open_fd_regular(sl->file, &fd, e, sizeof e) != RF_OK) {
    snprintf(why, whylen, "cannot open it again");
    return -1;
  }
  /* decode in place: the raw bytes in the tail of out's storage, read
   * forwards into doubles (8 bytes each, at least w) */
  unsigned char *raw = (unsigned char *)out + n * sizeof *out - bytes;
  size_t got = 0;
  while (got < bytes) {
    ssize_t r = pread(fd, raw + got, bytes - got, (off_t)(sl->pix_off + got));
    if (r <= 0) break;
    got += (size_t)r;
  }
  close(fd);
  if (got != bytes) {
    snprintf(why, whylen, "its Pixel Data ends early");
    return -1;
  }
  unsigned bits = h->bits_stored;
  uint64_t mask = bits >= 32 ? 0xffffffffull : ((uint64_t)1 << bits) - 1;
  for (size_t i = 0; i < n; i++) {
    const unsigned char *p = raw + i * w;
    uint32_t v = w == 1 ? p[0] : w == 2 ? u16(p, sl->pix_big) : u32(p, sl->pix_big);
    uint64_t u = v & mask;
    out[i] = h->pixel_rep == 1 && bits > 0 && ((u >> (bits - 1)) & 1) ? (double)(int64_t)(u | ~mask) : (double)u;
  }
  return 0;
}

/* Text from a file (a UID, PhotometricInterpretation, GDCM's reason) may
 * hold anything: the message stays one line. */
static void one_line(char *errbuf) {
  for (char *c = errbuf; c && *c; c++)
    if ((unsigned char)*c < 32 || *c == 127) *c = '?';
}

static rf_status dsrc_read(void *p, int64_t z, int64_t nz, void *planes, char *errbuf,
                           size_t errlen) {
  dsrc *d = p;
  size_t plane = (size_t)d->s[0].h.rows * d->s[0].h.cols;
  char why[200];
  for (int64_t k = 0; k < nz; k++) {
    dslice *sl = &d->s[z + k];
    if (read_pixels(sl, d->tmp, why, sizeof why) != 0) {
      rf_status r = rf__errf(errbuf, errlen, RF_ECORRUPT, "%s: slice %lld: %s", sl->file, (long long)(z + k), why);
      one_line(errbuf);
      return r;
    }
    for (size_t i = 0; i < plane; i++) {
      double v = d->tmp[i] * sl->h.slope + sl->h.inter;
      if ((d->dtype == RF_DTYPE_INT16 && !int16_value(v)) ||
          rf__store_value_to(d->dtype, planes, plane * (size_t)k + i, v) != 0)
        return rf__errf(errbuf, errlen, RF_ERANGE, "%s: slice %lld: value %g does not fit %s", sl->file,
                        (long long)(z + k), v, rf_dtype_name(d->dtype));
    }
  }
  return RF_OK;
}

static int by_pos(const void *a, const void *b) {
  double x = ((const dslice *)a)->pos, y = ((const dslice *)b)->pos;
  return x < y ? -1 : x > y;
}

/* The series of the files, for a refusal: a first line naming the
 * problem (several series and no choice, or no series `want`), then one line
 * per series (as many as fit). */
static rf_status list_series(const char *dir, dslice *all, size_t n, const char *want, char *errbuf,
                             size_t errlen) {
  size_t nseries = 0;
  for (size_t i = 0; i < n; i++) {
    size_t j = 0;
    while (j < i && strcmp(all[j].h.series, all[i].h.series)) j++;
    nseries += j == i;
  }
  rf_status r = want ? rf__errf(errbuf, errlen, RF_ENOENT, "%s: no series %s among its %zu DICOM series:", dir,
                                want, nseries)
                     : rf__errf(errbuf, errlen, RF_EFORMAT,
                                "%s: %zu DICOM series; choose one with --series=UID:", dir, nseries);
  if (!errbuf || !errlen) return r;
  size_t listed = 0;
  for (size_t i = 0; i < n; i++) {
    size_t j = 0, count = 0;
    while (j < i && strcmp(all[j].h.series, all[i].h.series)) j++;
    if (j < i) continue;
    for (size_t k = i; k < n; k++) count += !strcmp(all[k].h.series, all[i].h.series);
    size_t used = strlen(errbuf);
    char line[300];
    int m = snprintf(line, sizeof line, "%s %s (%zu slice%s, %ux%u%s%s)", listed ? ";" : "", all[i].h.series, count,
                     count == 1 ? "" : "s", all[i].h.cols, all[i].h.rows, all[i].h.desc[0] ? ", " : "",
                     all[i].h.desc);
    for (char *c = line; m > 0 && *c; c++)
      if ((unsigned char)*c < 32 || *c == 127) *c = '?'; /* the file's text stays one line */
    if (m < 0 || used + (size_t)m + 40 >= errlen) {
      snprintf(errbuf + used, errlen - used, "; and %zu more", nseries - listed);
      break;
    }
    memcpy(errbuf + used, line, (size_t)m + 1);
    listed++;
  }
  return r;
}

/* The slices' common geometry and type, checked; the series sorted. */
static rf_status check_series(dsrc *d, double sp[3], char *errbuf, size_t errlen) {
  dslice *s = d->s;
  const rf__dcm_header *h0 = &s[0].h;
  for (size_t i = 0; i < d->n; i++) {
    const rf__dcm_header *h = &s[i].h;
    const char *f = s[i].file;
    if (h->frames != 1)
      return rf__errf(errbuf, errlen, RF_EFORMAT, "%s: %u frames (only single-frame slices are read)", f, h->frames);
    if (h->spp != 1 || strncmp(h->photometric, "MONOCHROME", 10))
      return rf__errf(errbuf, errlen, RF_EDTYPE, "%s: %u samples per pixel, %s (only grey images are read)", f,
                      h->spp, h->photometric[0] ? h->photometric : "no PhotometricInterpretation");
    if ((h->bits_alloc != 8 && h->bits_alloc != 16 && h->bits_alloc != 32) || h->bits_stored == 0 ||
        h->bits_stored > h->bits_alloc || h->high_bit + 1 != h->bits_stored || h->pixel_rep > 1)
      return rf__errf(errbuf, errlen, RF_EDTYPE,
                      "%s: BitsAllocated %u, BitsStored %u, HighBit %u, PixelRepresentation %u are not read", f,
                      h->bits_alloc, h->bits_stored, h->high_bit, h->pixel_rep);
    if (h->rows != h0->rows || h->cols != h0->cols)
      return rf__errf(errbuf, errlen, RF_EFORMAT, "%s: %ux%u, but %s is %ux%u", f, h->cols, h->rows, s[0].file,
                      h0->cols, h0->rows);
    if (!(h->slope != 0) || !isfinite(h->slope) || !isfinite(h->inter))
      return rf__errf(errbuf, errlen, RF_ERANGE, "%s: RescaleSlope %g, RescaleIntercept %g", f, h->slope, h->inter);
    if (d->n > 1 && (!h->have_ipp || !h->have_iop))
      return rf__errf(errbuf, errlen, RF_EFORMAT,
                      "%s: no ImagePositionPatient or ImageOrientationPatient (needed to order the slices)", f);
    for (int a = 0; a < 6 && d->n > 1; a++)
      if (fabs(h->iop[a] - h0->iop[a]) > 1e-4)
        return rf__errf(errbuf, errlen, RF_EFORMAT, "%s: ImageOrientationPatient differs from %s's", f, s[0].file);
    if (h->have_ps != h0->have_ps || (h->have_ps && (h->ps[0] != h0->ps[0] || h->ps[1] != h0->ps[1])))
      return rf__errf(errbuf, errlen, RF_EFORMAT, "%s: PixelSpacing differs from %s's", f, s[0].file);
  }
  if (h0->have_ps) {
    if (!rf__spacing_ok(h0->ps[1])) return rf__spacing_error(errbuf, errlen, s[0].file, "PixelSpacing", h0->ps[1]);
    if (!rf__spacing_ok(h0->ps[0])) return rf__spacing_error(errbuf, errlen, s[0].file, "PixelSpacing", h0->ps[0]);
    sp[0] = h0->ps[1], sp[1] = h0->ps[0];
  }
  sp[2] = h0->thickness > 0 ? h0->thickness : 1;
  if (d->n < 2) {
    if (!rf__spacing_ok(sp[2])) return rf__spacing_error(errbuf, errlen, s[0].file, "SliceThickness", sp[2]);
    return RF_OK;
  }
  const double *r = h0->iop, *c = h0->iop + 3;
  double nrm[3] = {r[1] * c[2] - r[2] * c[1], r[2] * c[0] - r[0] * c[2], r[0] * c[1] - r[1] * c[0]};
  double len = sqrt(nrm[0] * nrm[0] + nrm[1] * nrm[1] + nrm[2] * nrm[2]);
  if (!(len > 0.5))
    return rf__errf(errbuf, errlen, RF_EFORMAT, "%s: ImageOrientationPatient has no slice normal", s[0].file);
  for (size_t i = 0; i < d->n; i++)
    s[i].pos = (s[i].h.ipp[0] * nrm[0] + s[i].h.ipp[1] * nrm[1] + s[i].h.ipp[2] * nrm[2]) / len;
  qsort(s, d->n, sizeof *s, by_pos);
  double span = s[d->n - 1].pos - s[0].pos, gap = span / (double)(d->n - 1), least = span;
  for (size_t i = 1; i < d->n; i++) {
    double g = s[i].pos - s[i - 1].pos;
    if (!(g > 1e-6 * (fabs(s[i].pos) + 1)))
      return rf__errf(errbuf, errlen, RF_EFORMAT, "%s and %s: two slices at position %g along the normal",
                      s[i - 1].file, s[i].file, s[i].pos);
    if (g < least) least = g;
  }
  for (size_t i = 1; i < d->n; i++) {
    double g = s[i].pos - s[i - 1].pos;
    if (g - least > 1e-3 * least)
      return rf__errf(errbuf, errlen, RF_EFORMAT,
                      "%s: slices not evenly spaced: %g from %s, but %g between the closest (a slice missing?)",
                      s[i].file, g, s[i - 1].file, least);
  }
  if (!rf__spacing_ok(gap)) return rf__spacing_error(errbuf, errlen, d->dir, "slice positions", gap);
  sp[2] = gap;
  return RF_OK;
}

/* The stored values' range a header allows. */
static void stored_range(const rf__dcm_header *h, double *lo, double *hi) {
  double top = ldexp(1.0, (int)h->bits_stored);
  if (h->pixel_rep) *lo = -top / 2, *hi = top / 2 - 1;
  else *lo = 0, *hi = top - 1;
}

/* int16 if every value of the series is an integer in its range, else
 * float32: from the headers when their ranges decide, else from the values
 * (a first pass over the slices, one at a time). */
static rf_status choose_type(dsrc *d, char *errbuf, size_t errlen) {
  int fits = 1;
  for (size_t i = 0; i < d->n && fits; i++) {
    const rf__dcm_header *h = &d->s[i].h;
    double lo, hi;
    stored_range(h, &lo, &hi);
    double a = lo * h->slope + h->inter, b = hi * h->slope + h->inter;
    fits = h->slope == floor(h->slope) && h->inter == floor(h->inter) && int16_value(a) && int16_value(b);
  }
  if (fits) {
    d->dtype = RF_DTYPE_INT16;
    return RF_OK;
  }
  size_t plane = (size_t)d->s[0].h.rows * d->s[0].h.cols;
  char why[200];
  d->dtype = RF_DTYPE_INT16;
  for (size_t i = 0; i < d->n && d->dtype == RF_DTYPE_INT16; i++) {
    dslice *sl = &d->s[i];
    if (read_pixels(sl, d->tmp, why, sizeof why) != 0)
      return rf__errf(errbuf, errlen, RF_ECORRUPT, "%s: slice %zu: %s", sl->file, i, why);
    for (size_t k = 0; k < plane; k++)
      if (!int16_value(d->tmp[k] * sl->h.slope + sl->h.inter)) {
        d->dtype = RF_DTYPE_FLOAT32;
        break;
      }
  }
  return RF_OK;
}

rf_status rf__dicom_open(const char *path, const rf_read_hints *hints, rf__slabsrc *src,
                         char *errbuf, size_t errlen) {
  char **names = NULL, why[200];
  size_t nn = 0, nall = 0, skipped = 0;
  dslice *all = NULL;
  dsrc *d = calloc(1, sizeof *d);
  rf_status r;
  double sp[3] = {1, 1, 1};
  if (!d) return rf__errf(errbuf, errlen, RF_ENOMEM, "%s: out of memory", path);
  d->dir = path;
  char modwhy[700];
  if (!dcm_ready(modwhy, sizeof modwhy)) {
    free(d);
    return rf__errf(errbuf, errlen, RF_EFORMAT, "%s: %s", path, modwhy);
  }
  if ((r = rf__list_dir(path, NULL, &names, &nn, errbuf, errlen)) != RF_OK) goto fail;
  if (!(all = calloc(nn ? nn : 1, sizeof *all))) goto nomem;
  for (size_t i = 0; i < nn; i++) {
    if (!dicm_file(names[i])) continue;
    dslice *sl = &all[nall];
    const char *bad = NULL;
    pixloc px;
    if (dicom_framed(names[i], &px, &bad) != 0) {
      r = rf__errf(errbuf, errlen, RF_EFORMAT, "%s: not a sound DICOM file: %s", names[i], bad);
      goto fail;
    }
    if (dcm_header(names[i], &sl->h, why, sizeof why) != 0) {
      r = rf__errf(errbuf, errlen, RF_EFORMAT, "%s: not a readable DICOM file: %s", names[i], why);
      goto fail;
    }
    /* a DICOMDIR, a report, a presentation state: no image, not a slice */
    if (!sl->h.rows || !sl->h.cols || !sl->h.series[0]) {
      skipped++;
      continue;
    }
    sl->pix_off = px.off, sl->pix_len = px.len, sl->pix_big = px.big;
    sl->file = names[i], names[i] = NULL;
    nall++;
  }
  if (!nall) {
    r = rf__errf(errbuf, errlen, RF_EFORMAT, "%s: no DICOM image among its %zu DICOM files", path, skipped);
    goto fail;
  }
  const char *want = hints ? hints->series : NULL;
  if (!want) {
    for (size_t i = 1; i < nall; i++)
      if (strcmp(all[i].h.series, all[0].h.series)) {
        r = list_series(path, all, nall, NULL, errbuf, errlen);
        goto fail;
      }
    want = all[0].h.series;
  }
  if (!(d->s = calloc(nall, sizeof *d->s))) goto nomem;
  for (size_t i = 0; i < nall; i++)
    if (!strcmp(all[i].h.series, want)) d->s[d->n++] = all[i], all[i].file = NULL;
  if (!d->n) {
    r = list_series(path, all, nall, want, errbuf, errlen);
    goto fail;
  }
  /* the claim of each header against its file, before any pixel buffer */
  for (size_t i = 0; i < d->n; i++) {
    const rf__dcm_header *h = &d->s[i].h;
    double need = (double)h->rows * h->cols * (h->bits_alloc / 8 ? h->bits_alloc / 8 : 1);
    double ratio = h->packing == 0 ? 1 : h->packing == 1 ? RF__GZ_MAX_RATIO : 32768;
    long long have = file_size(d->s[i].file);
    if (need > (double)have * ratio) {
      r = rf__errf(errbuf, errlen, RF_EFORMAT,
                   "%s: %ux%u %u-bit pixels (%.0f bytes) cannot come from a %lld-byte file (%s)", d->s[i].file,
                   h->cols, h->rows, h->bits_alloc, need, have, h->syntax);
      goto fail;
    }
  }
  if ((r = check_series(d, sp, errbuf, errlen)) != RF_OK) goto fail;
  src->info.dims[0] = d->s[0].h.cols, src->info.dims[1] = d->s[0].h.rows;
  src->info.dims[2] = (int64_t)d->n;
  src->info.dtype = RF_DTYPE_FLOAT32;
  for (int a = 0; a < 3; a++) src->info.spacing[a] = hints && hints->have_spacing ? hints->spacing[a] : sp[a];
  if ((r = rf_volume_info_check(&src->info)) != RF_OK) {
    r = rf__errf(errbuf, errlen, r, "%s: %lldx%lldx%lld is too large or has bad spacing", path,
                 (long long)src->info.dims[0], (long long)src->info.dims[1], (long long)src->info.dims[2]);
    goto fail;
  }
  if (!(d->tmp = malloc((size_t)d->s[0].h.rows * d->s[0].h.cols * sizeof *d->tmp))) goto nomem;
  if ((r = choose_type(d, errbuf, errlen)) != RF_OK) goto fail;
  src->info.dtype = d->dtype;
  src->own = d, src->own_read = dsrc_read, src->own_close = dsrc_free, src->series_used = 1;
  for (size_t i = 0; i < nall; i++) free(all[i].file);
  free(all);
  rf__free_names(names, nn);
  return RF_OK;
nomem:
  r = rf__errf(errbuf, errlen, RF_ENOMEM, "%s: out of memory", path);
fail:
  for (size_t i = 0; i < nall; i++) free(all[i].file);
  free(all);
  rf__free_names(names, nn);
  dsrc_free(d);
  one_line(errbuf);
  return r;
}

#endif
