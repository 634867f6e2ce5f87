/* rf_volume_read: open the file, let every reader in the table score it from
 * its name and first bytes, and hand it to the most confident one (raw is the
 * fallback that needs hints). Also the helpers all readers share: opening a
 * regular file with a clear error, exact reads, byte swapping.
 *
 * A new format is one file and one line in `readers`.
 */
#include <ctype.h>
#include <errno.h>
#include <fcntl.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "readers/readers.h"
#include "rf_internal.h"

static const rf__reader *const readers[] = {
    &rf__reader_nrrd,
    &rf__reader_nifti,
    &rf__reader_metaimage,
    &rf__reader_rfb,
    &rf__reader_raw,
};
#define N_READERS (sizeof readers / sizeof readers[0])

/* Bytes of the file's start shown to the probes. */
#define PROBE_BYTES 512

rf_status rf__open_regular(const char *path, const char *what, FILE **f, char *errbuf,
                           size_t errlen) {
  struct stat st;
  /* O_NONBLOCK: opening a FIFO must not wait for a writer; the type is
   * checked before any read, and cleared again for the regular file. */
  int fd = open(path, O_RDONLY | O_NONBLOCK | O_CLOEXEC), fl;
  *f = NULL;
  if (fd < 0) {
    int e = errno;
    if (e == ENOENT || e == ENOTDIR)
      return rf__errf(errbuf, errlen, RF_ENOENT, "%s: no such file", what);
    return rf__errf(errbuf, errlen, RF_EIO, "%s: cannot open: %s", what, strerror(e));
  }
  if (fstat(fd, &st) != 0) {
    int e = errno;
    close(fd);
    return rf__errf(errbuf, errlen, RF_EIO, "%s: cannot stat: %s", what, strerror(e));
  }
  if (!S_ISREG(st.st_mode)) {
    close(fd);
    return rf__errf(errbuf, errlen, RF_EIO, "%s: not a regular file (%s)", what,
                    rf__file_kind(st.st_mode));
  }
  if ((fl = fcntl(fd, F_GETFL)) < 0 || fcntl(fd, F_SETFL, fl & ~O_NONBLOCK) < 0 ||
      !(*f = fdopen(fd, "rb"))) {
    int e = errno;
    close(fd);
    return rf__errf(errbuf, errlen, e == ENOMEM ? RF_ENOMEM : RF_EIO, "%s: cannot open: %s",
                    what, strerror(e));
  }
  return RF_OK;
}

long long rf__bytes_left(FILE *f) {
  struct stat st;
  long long pos = (long long)ftello(f);
  if (pos < 0 || fstat(fileno(f), &st) != 0) return -1;
  return (long long)st.st_size > pos ? (long long)st.st_size - pos : 0;
}

rf_status rf__no_reader(const char *path, const char *format, const char *lib, char *errbuf,
                        size_t errlen) {
  return rf__errf(errbuf, errlen, RF_EFORMAT,
                  "%s: %s: this build of RayFront has no %s reader (built without %s)", path,
                  format, format, lib);
}

rf_status rf__read_exact(FILE *f, void *buf, size_t n, size_t *got) {
  size_t r = fread(buf, 1, n, f);
  if (got) *got = r;
  if (r == n) return RF_OK;
  return ferror(f) ? RF_EIO : RF_ETRUNC;
}

int rf__host_little(void) {
  const uint16_t one = 1;
  unsigned char b;
  memcpy(&b, &one, 1);
  return b == 1;
}

void rf__swap_bytes(void *buf, size_t n, size_t width) {
  unsigned char *p = buf;
  for (size_t i = 0; i < n; i++, p += width) {
    for (size_t a = 0, b = width - 1; a < b; a++, b--) {
      unsigned char t = p[a];
      p[a] = p[b];
      p[b] = t;
    }
  }
}

char *rf__path_beside(const char *path, const char *name) {
  const char *slash = strrchr(path, '/');
  size_t dir = name[0] == '/' || !slash ? 0 : (size_t)(slash - path) + 1;
  size_t n = strlen(name);
  char *full = malloc(dir + n + 1);
  if (!full) return NULL;
  memcpy(full, path, dir);
  memcpy(full + dir, name, n + 1);
  return full;
}

int rf__has_ext(const char *path, const char *ext) {
  size_t n = strlen(path), m = strlen(ext);
  if (n < m) return 0;
  for (size_t i = 0; i < m; i++)
    if (tolower((unsigned char)path[n - m + i]) != tolower((unsigned char)ext[i])) return 0;
  return 1;
}

/* The reader with the highest probe score (ties: the first in the table). */
const rf__reader *rf__choose_reader(FILE *f, const char *path) {
  unsigned char head[PROBE_BYTES];
  size_t n = fread(head, 1, sizeof head, f);
  const rf__reader *best = NULL;
  int best_score = RF__PROBE_NO;
  for (size_t i = 0; i < N_READERS; i++) {
    int score = readers[i]->probe(path, head, n);
    if (score > best_score) best = readers[i], best_score = score;
  }
  return best;
}

rf_status rf_volume_read(const char *path, const rf_read_hints *hints, rf_volume **out,
                         char *errbuf, size_t errlen) {
  FILE *f = NULL;
  const rf__reader *r;
  rf_status s;
  if (errbuf && errlen) errbuf[0] = '\0';
  if (out) *out = NULL;
  if (!path || !out) return rf__errf(errbuf, errlen, RF_EINVAL, "rf_volume_read: no path or out");
  int claimed = 0;
  s = rf__path_read(path, hints, out, &claimed, errbuf, errlen);
  if (claimed || s != RF_OK) return s;
  if ((s = rf__open_regular(path, path, &f, errbuf, errlen)) != RF_OK) return s;
  r = rf__choose_reader(f, path);
  if (!r) {
    s = rf__errf(errbuf, errlen, RF_EFORMAT, "%s: unrecognised file format", path);
    goto done;
  }
  if (fseeko(f, 0, SEEK_SET) != 0) {
    s = rf__errf(errbuf, errlen, RF_EIO, "%s: cannot seek: %s", path, strerror(errno));
    goto done;
  }
  s = r->read(f, path, hints, out, errbuf, errlen);
  if (s != RF_OK) rf_volume_close(out);
done:
  fclose(f);
  return s;
}
