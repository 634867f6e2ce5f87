/* rf_volume_identity: 32 bytes that tell whether two hosts see the same
 * volume file, without reading it whole. MPI ranks compare them at start-up
 * before any of them streams gigabytes of planes.
 *
 * A brick store (.rfb) is named by rf_store_identity (its header and index
 * CRC-32s: they cover every frame's CRC). Any other file by its size and a
 * hash of a fixed sample of its bytes: the first 64 KiB (the header of every
 * format and the start of the data), 16 blocks of 4 KiB at evenly spaced
 * offsets and the last 4 KiB, at most 132 KiB read. No modification time:
 * copies of one file on different nodes have different ones. Two files of
 * the same size that differ only outside the sample are not told apart; a
 * stale copy, another data set or another header is.
 */
#include <errno.h>
#include <string.h>

#include "rayfront/store.h"
#include "readers/readers.h"
#include "rf_internal.h"

#define HEAD_BYTES (64 * 1024)
#define BLOCK_BYTES 4096
#define BLOCKS 16

/* Four FNV-1a 64-bit lanes with distinct offset bases. */
typedef struct fnv4 {
  uint64_t h[4];
} fnv4;

static void fnv4_init(fnv4 *f) {
  static const uint64_t base[4] = {0xcbf29ce484222325ull, 0x84222325cbf29ce4ull,
                                   0x9e3779b97f4a7c15ull, 0xbf58476d1ce4e5b9ull};
  memcpy(f->h, base, sizeof f->h);
}

static void fnv4_add(fnv4 *f, const void *p, size_t n) {
  const unsigned char *b = p;
  for (size_t i = 0; i < n; i++)
    for (int l = 0; l < 4; l++) f->h[l] = (f->h[l] ^ (uint64_t)(b[i] + l)) * 0x100000001b3ull;
}

static rf_status hash_at(FILE *f, const char *path, long long off, size_t n, fnv4 *h,
                         char *errbuf, size_t errlen) {
  unsigned char buf[HEAD_BYTES];
  size_t got;
  if (fseeko(f, (off_t)off, SEEK_SET) != 0)
    return rf__errf(errbuf, errlen, RF_EIO, "%s: cannot seek: %s", path, strerror(errno));
  rf_status s = rf__read_exact(f, buf, n, &got);
  if (s != RF_OK)
    return rf__errf(errbuf, errlen, s, "%s: cannot read %zu bytes at offset %lld", path, n, off);
  fnv4_add(h, &off, sizeof off);
  fnv4_add(h, buf, n);
  return RF_OK;
}

rf_status rf_volume_identity(const char *path, uint8_t digest[32], char *errbuf, size_t errlen) {
  FILE *f = NULL;
  fnv4 h;
  rf_status s;
  if (errbuf && errlen) errbuf[0] = '\0';
  if (!path || !digest) return rf__errf(errbuf, errlen, RF_EINVAL, "rf_volume_identity: no path");
  if (rf__has_ext(path, ".rfb")) {
    rf_store *d = NULL;
    if ((s = rf_store_open(&d, path, NULL, errbuf, errlen)) != RF_OK) return s;
    rf_store_identity(d, digest);
    rf_store_close(&d);
    return RF_OK;
  }
  if ((s = rf__open_regular(path, path, &f, errbuf, errlen)) != RF_OK) return s;
  long long size = rf__bytes_left(f);
  if (size < 0) {
    fclose(f);
    return rf__errf(errbuf, errlen, RF_EIO, "%s: cannot tell its size", path);
  }
  fnv4_init(&h);
  fnv4_add(&h, &size, sizeof size);
  long long head = size < HEAD_BYTES ? size : HEAD_BYTES;
  s = hash_at(f, path, 0, (size_t)head, &h, errbuf, errlen);
  if (s == RF_OK && size > HEAD_BYTES) {
    long long span = size - BLOCK_BYTES; /* block starts in [0, span] */
    for (int i = 0; i <= BLOCKS && s == RF_OK; i++) {
      long long off = span < 0 ? 0 : span / BLOCKS * i;
      size_t n = size < BLOCK_BYTES ? (size_t)size : BLOCK_BYTES;
      if (i == BLOCKS) off = size - (long long)n; /* the last bytes */
      s = hash_at(f, path, off, n, &h, errbuf, errlen);
    }
  }
  fclose(f);
  if (s != RF_OK) return s;
  for (int l = 0; l < 4; l++)
    for (int b = 0; b < 8; b++) digest[8 * l + b] = (uint8_t)(h.h[l] >> (8 * b));
  return RF_OK;
}
