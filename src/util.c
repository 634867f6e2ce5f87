/* Small services the library's files share: crash-safe output files (write
 * a temporary, fsync, rename) and the system-call/allocator seam they and
 * the writers go through (rf__sys: the C library unless a test installs its
 * own functions). Error lines and the clock are in base.c. */
#include <errno.h>
#include <fcntl.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include "rf_internal.h"

static int sys_fclose(FILE *f) { return fclose(f); }
static FILE *sys_fopen(const char *p, const char *m) { return fopen(p, m); }

static const rf__sys libc_sys = {sys_fopen, fsync, sys_fclose, rename, unlink,
                                 malloc,    calloc, realloc};
static rf__sys sys = {sys_fopen, fsync, sys_fclose, rename, unlink, malloc, calloc, realloc};

void rf__sys_set(const rf__sys *s) {
  rf__sys t = libc_sys;
  if (s) {
    if (s->fopen) t.fopen = s->fopen;
    if (s->fsync) t.fsync = s->fsync;
    if (s->fclose) t.fclose = s->fclose;
    if (s->rename) t.rename = s->rename;
    if (s->unlink) t.unlink = s->unlink;
    if (s->malloc) t.malloc = s->malloc;
    if (s->calloc) t.calloc = s->calloc;
    if (s->realloc) t.realloc = s->realloc;
  }
  sys = t;
}

void *rf__malloc(size_t n) { return sys.malloc(n); }
void *rf__calloc(size_t n, size_t size) { return sys.calloc(n, size); }
void *rf__realloc(void *p, size_t n) { return sys.realloc(p, n); }

/* The temporary is created exclusively ("x": O_EXCL), so a stale file or a
 * planted symlink of the same name is never written through; a name that
 * exists is skipped for the next. */
rf_status rf__atomic_open(const char *path, char *tmp, size_t tmplen, FILE **f) {
  static unsigned counter;
  *f = NULL;
  for (int tries = 0; tries < 100; tries++) {
    unsigned n = __atomic_fetch_add(&counter, 1u, __ATOMIC_RELAXED);
    if (snprintf(tmp, tmplen, "%s.tmp.%ld.%u", path, (long)getpid(), n) >= (int)tmplen) {
      errno = ENAMETOOLONG;
      return RF_EINVAL;
    }
    *f = sys.fopen(tmp, "wbx");
    if (*f) return RF_OK;
    if (errno != EEXIST) break;
  }
  return RF_EWRITE;
}

/* Make the rename durable: fsync the directory that holds path. A failure
 * here loses nothing already written, so it is not reported. */
static void sync_parent(const char *path) {
  const char *slash = strrchr(path, '/');
  char dir[4096];
  size_t n = slash ? (size_t)(slash - path) : 0;
  if (slash && n == 0) n = 1; /* "/file" */
  if (n >= sizeof dir) return;
  if (slash) memcpy(dir, path, n);
  else dir[n++] = '.';
  dir[n] = '\0';
  int fd = open(dir, O_RDONLY | O_CLOEXEC);
  if (fd < 0) return;
  (void)sys.fsync(fd);
  close(fd);
}

rf_status rf__atomic_commit(const char *path, const char *tmp, FILE *f) {
  int e = ferror(f) ? EIO : 0;
  if (fflush(f) != 0 && !e) e = errno ? errno : EIO;
  if (sys.fsync(fileno(f)) != 0 && errno != EINVAL && !e) e = errno ? errno : EIO;
  if (sys.fclose(f) != 0 && !e) e = errno ? errno : EIO;
  if (!e && sys.rename(tmp, path) == 0) {
    sync_parent(path);
    return RF_OK;
  }
  if (!e) e = errno ? errno : EIO;
  sys.unlink(tmp);
  errno = e;
  return RF_EWRITE;
}

void rf__atomic_abort(const char *tmp, FILE *f) {
  int e = errno;
  if (f) sys.fclose(f);
  if (tmp) sys.unlink(tmp);
  errno = e;
}

rf_status rf__write_atomic(const char *path, rf__put_fn put, void *ctx, char *errbuf,
                           size_t errlen) {
  size_t tmplen = strlen(path) + 32;
  char *tmp = rf__malloc(tmplen);
  FILE *f = NULL;
  rf_status st;
  if (!tmp) return rf__errf(errbuf, errlen, RF_ENOMEM, "%s: out of memory", path);
  if ((st = rf__atomic_open(path, tmp, tmplen, &f)) != RF_OK)
    st = rf__errf(errbuf, errlen, st, "%s: cannot create: %s", path, strerror(errno));
  else if ((st = put(f, ctx, errbuf, errlen)) != RF_OK)
    rf__atomic_abort(tmp, f);
  else if ((st = rf__atomic_commit(path, tmp, f)) != RF_OK)
    st = rf__errf(errbuf, errlen, st, "%s: cannot write: %s", path, strerror(errno));
  free(tmp);
  return st;
}
