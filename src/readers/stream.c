/* Byte streams the readers pull voxel data from: a plain file, or a gzip or
 * zlib stream inflated on the fly (gzip members may follow one another; each
 * member's CRC is checked when the reader ends the stream). Exact reads and
 * skips, one 64 KiB input buffer whatever the volume size. Ending a stream
 * requires the member to end where the header's bytes do: data that would
 * inflate further is refused after one byte, never inflated to its end.
 *
 * A stream never reports a short read as an error: it returns what it got,
 * and the reader, which knows how much it wanted, words the message.
 */
#include <errno.h>
#include <limits.h>
#include <stdlib.h>
#include <string.h>

#include "readers/readers.h"
#include "rf_internal.h"

#define IN_CAP (1 << 16)

rf_status rf__stream_init(rf__stream *s, FILE *f, const char *codec, const char *path,
                          char *errbuf, size_t errlen) {
  memset(s, 0, sizeof *s);
  s->f = f, s->codec = codec, s->gz = codec != NULL;
  s->path = path, s->errbuf = errbuf, s->errlen = errlen;
  if (!s->gz) return RF_OK;
  if (!(s->in = malloc(IN_CAP))) return rf__errf(errbuf, errlen, RF_ENOMEM, "%s: out of memory", path);
  if (inflateInit2(&s->zs, 15 + 32) != Z_OK) { /* 32: gzip or zlib header */
    free(s->in);
    s->in = NULL;
    return rf__errf(errbuf, errlen, RF_ENOMEM, "%s: cannot start zlib", path);
  }
  s->zinit = 1;
  return RF_OK;
}

void rf__stream_close(rf__stream *s) {
  if (s->zinit) inflateEnd(&s->zs);
  free(s->in);
  s->in = NULL;
  s->zinit = 0;
}

static rf_status gz_error(rf__stream *s, int ret) {
  if (ret == Z_MEM_ERROR) return rf__errf(s->errbuf, s->errlen, RF_ENOMEM, "%s: out of memory in zlib", s->path);
  return rf__errf(s->errbuf, s->errlen, RF_ECORRUPT, "%s: corrupt %s data (%s)", s->path,
                  s->codec, s->zs.msg ? s->zs.msg : "bad stream");
}

/* Top up the input buffer if it is empty; 0 when the file has no more. */
static int refill(rf__stream *s) {
  if (s->zs.avail_in > 0) return 1;
  if (s->eof) return 0;
  s->zs.next_in = s->in;
  s->zs.avail_in = (uInt)fread(s->in, 1, IN_CAP, s->f);
  s->eof = s->zs.avail_in == 0;
  return !s->eof;
}

/* Inflate up to n bytes into dst (dst may be a scratch buffer). */
static rf_status gz_read(rf__stream *s, unsigned char *dst, size_t n, size_t *got) {
  *got = 0;
  while (*got < n) {
    if (s->ended) { /* a member ended: another may follow */
      if (!refill(s)) break;
      int r = inflateReset(&s->zs);
      if (r != Z_OK) return gz_error(s, r);
      s->ended = 0;
    }
    int more = refill(s);
    size_t room = n - *got > UINT_MAX ? UINT_MAX : n - *got;
    s->zs.next_out = dst + *got;
    s->zs.avail_out = (uInt)room;
    int ret = inflate(&s->zs, Z_NO_FLUSH);
    *got += room - s->zs.avail_out;
    s->produced += room - s->zs.avail_out;
    if (ret == Z_STREAM_END) s->ended = 1;
    else if (ret == Z_BUF_ERROR && !more) break; /* input gone mid-member */
    else if (ret != Z_OK) return gz_error(s, ret); /* incl. no progress with input left */
  }
  if (ferror(s->f)) return rf__errf(s->errbuf, s->errlen, RF_EIO, "%s: read error", s->path);
  return RF_OK;
}

rf_status rf__stream_read(rf__stream *s, void *buf, size_t n, size_t *got) {
  size_t dummy;
  if (!got) got = &dummy;
  if (s->gz) return gz_read(s, buf, n, got);
  *got = fread(buf, 1, n, s->f);
  if (*got < n && ferror(s->f)) return rf__errf(s->errbuf, s->errlen, RF_EIO, "%s: read error", s->path);
  return RF_OK;
}

rf_status rf__stream_skip(rf__stream *s, unsigned long long n, unsigned long long *skipped) {
  unsigned char junk[4096];
  *skipped = 0;
  if (!s->gz) {
    long long left = rf__bytes_left(s->f);
    unsigned long long step = left >= 0 && (unsigned long long)left < n ? (unsigned long long)left : n;
    if (step > 0 && fseeko(s->f, (off_t)step, SEEK_CUR) != 0)
      return rf__errf(s->errbuf, s->errlen, RF_EIO, "%s: cannot seek: %s", s->path, strerror(errno));
    *skipped = step;
    return RF_OK;
  }
  while (*skipped < n) {
    size_t want = n - *skipped < sizeof junk ? (size_t)(n - *skipped) : sizeof junk, got;
    rf_status st = gz_read(s, junk, want, &got);
    if (st != RF_OK) return st;
    *skipped += got;
    if (got < want) break;
  }
  return RF_OK;
}

rf_status rf__stream_end(rf__stream *s) {
  unsigned char extra;
  if (!s->gz) return RF_OK;
  /* Room for one byte only: the member must end exactly where the header's
   * bytes do. A byte more is refused at once, so a small file hiding a
   * gigabyte of zeros costs one inflate call, not the gigabyte. */
  while (!s->ended) {
    int more = refill(s);
    s->zs.next_out = &extra;
    s->zs.avail_out = 1;
    int ret = inflate(&s->zs, Z_NO_FLUSH);
    if (s->zs.avail_out == 0)
      return rf__errf(s->errbuf, s->errlen, RF_EFORMAT,
                      "%s: %s data holds more than the %llu bytes the header promises",
                      s->path, s->codec, s->produced);
    if (ret == Z_STREAM_END) break;
    if (ret == Z_BUF_ERROR && !more)
      return rf__errf(s->errbuf, s->errlen, RF_ETRUNC,
                      "%s: %s data is truncated (no end of stream)", s->path, s->codec);
    if (ret != Z_OK) return gz_error(s, ret);
  }
  return RF_OK;
}
