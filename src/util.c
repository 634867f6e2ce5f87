/* Small services the library's files share: crash-safe output files (write
 * a temporary, fsync, rename) and the system-call/allocator seam they and
 * the writers go through (rf__sys: the C library unless a test installs its
 * own functions). Error lines and the clock are in base.c. */
#include <errno.h>
#include <fcntl.h>
#include <pthread.h>
#include <signal.h>
#include <stdarg.h>
#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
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

/* Output files: where the bytes of a destination go (rf__out_*). A path that
 * does not exist or holds a regular file is written crash-safely: a
 * temporary beside it, fsync, rename, the old file's mode kept. A symlink is
 * followed and its target replaced the same way. A character device or a
 * FIFO is written in place (so /dev/stdout and pipes work); a directory, a
 * block device or a socket is refused. */

/* ".tmp.PID.N" in the destination's directory: short, so any legal file
 * name can be a destination. */
int rf__tmp_name(const char *dest, unsigned n, char *buf, size_t len) {
  const char *slash = strrchr(dest, '/');
  int dir = slash ? (int)(slash - dest + 1) : 0;
  int k = snprintf(buf, len, "%.*s.tmp.%ld.%u", dir, dest, (long)getpid(), n);
  return k < 0 || (size_t)k >= len ? -1 : 0;
}

/* ---- temporaries to remove on a fatal signal ---- */

#define TMP_SLOTS 64
enum { SLOT_FREE, SLOT_BUSY, SLOT_SET };
static struct {
  atomic_int state;
  char path[4096];
} tmp_slots[TMP_SLOTS];

/* Set first by rf_output_remove_temporaries, which then waits until no
 * thread is between creating a temporary and registering it, then sweeps:
 * a thread that is killed with the process right after creating one would
 * otherwise leave it. Each side writes its flag, then reads the other's
 * (sequentially consistent), so one of them sees the other. */
static atomic_int tmp_dying, tmp_creating;

int rf__tmp_begin(sigset_t *old) {
  sigset_t all;
  sigfillset(&all);
  pthread_sigmask(SIG_BLOCK, &all, old); /* the handler never waits for its own thread */
  atomic_fetch_add(&tmp_creating, 1);
  if (!atomic_load(&tmp_dying)) return 0;
  atomic_fetch_sub(&tmp_creating, 1);
  pthread_sigmask(SIG_SETMASK, old, NULL);
  errno = EINTR;
  return -1;
}

void rf__tmp_end(const sigset_t *old) {
  atomic_fetch_sub(&tmp_creating, 1);
  pthread_sigmask(SIG_SETMASK, old, NULL);
}

int rf__tmp_register(const char *tmp) {
  if (strlen(tmp) >= sizeof tmp_slots[0].path) return -1;
  for (int i = 0; i < TMP_SLOTS; i++) {
    int expect = SLOT_FREE;
    if (atomic_compare_exchange_strong(&tmp_slots[i].state, &expect, SLOT_BUSY)) {
      memcpy(tmp_slots[i].path, tmp, strlen(tmp) + 1);
      atomic_store(&tmp_slots[i].state, SLOT_SET);
      return i;
    }
  }
  return -1;
}

void rf__tmp_unregister(int slot) {
  if (slot >= 0 && slot < TMP_SLOTS) atomic_store(&tmp_slots[slot].state, SLOT_FREE);
}

void rf_output_remove_temporaries(void) {
  atomic_store(&tmp_dying, 1);
  while (atomic_load(&tmp_creating) > 0) {} /* a few instructions: open and register */
  for (int i = 0; i < TMP_SLOTS; i++)
    if (atomic_load(&tmp_slots[i].state) == SLOT_SET) (void)unlink(tmp_slots[i].path);
}

/* ---- destinations ---- */

/* path with every symlink followed (a dangling one to the path it names),
 * malloc'ed; NULL when out of memory or in a loop (errno ELOOP). */
char *rf__out_resolve(const char *path) {
  char *p = strdup(path);
  for (int hops = 0; p && hops < 40; hops++) {
    struct stat st;
    char target[4096];
    if (lstat(p, &st) != 0 || !S_ISLNK(st.st_mode)) return p;
    ssize_t n = readlink(p, target, sizeof target - 1);
    if (n < 0) return p;
    target[n] = '\0';
    const char *slash = strrchr(p, '/');
    size_t dir = target[0] == '/' || !slash ? 0 : (size_t)(slash - p + 1);
    char *next = malloc(dir + (size_t)n + 1);
    if (next) {
      memcpy(next, p, dir);
      memcpy(next + dir, target, (size_t)n + 1);
    }
    free(p);
    p = next;
  }
  if (p) {
    free(p);
    errno = ELOOP;
  }
  return NULL;
}

rf_status rf__out_kind(const char *path, const char *name, rf__out_kind_t *kind, unsigned *mode,
                       char *errbuf, size_t errlen) {
  struct stat st;
  *kind = RF__OUT_NEW;
  *mode = 0;
  if (stat(path, &st) != 0) return RF_OK; /* creating it will say why, if it cannot */
  if (S_ISREG(st.st_mode)) {
    *kind = RF__OUT_REPLACE;
    *mode = (unsigned)(st.st_mode & 07777);
    return RF_OK;
  }
  if (S_ISCHR(st.st_mode) || S_ISFIFO(st.st_mode)) {
    *kind = RF__OUT_IN_PLACE;
    return RF_OK;
  }
  const char *what = S_ISDIR(st.st_mode)   ? "Is a directory"
                     : S_ISBLK(st.st_mode) ? "is a block device, not written over"
                     : S_ISSOCK(st.st_mode) ? "is a socket, not written over"
                                            : "is not a regular file, not written over";
  return rf__errf(errbuf, errlen, RF_EWRITE, "%s: cannot write: %s", name, what);
}

int rf__open_in_place(const char *path) {
  int fd = open(path, O_WRONLY | O_NONBLOCK | O_NOCTTY | O_CLOEXEC);
  if (fd < 0) {
    if (errno == ENXIO) errno = EPIPE; /* a FIFO nobody reads: never wait for one */
    return -1;
  }
  int fl = fcntl(fd, F_GETFL);
  if (fl >= 0) (void)fcntl(fd, F_SETFL, fl & ~O_NONBLOCK);
  return fd;
}

static void out_reset(rf__out *o) {
  free(o->path);
  free(o->tmp);
  rf__tmp_unregister(o->slot);
  memset(o, 0, sizeof *o);
  o->slot = -1;
}

int rf__tmp_create(const char *dest, unsigned tries, unsigned *counter, char *tmp, size_t len,
                   int (*create)(void *ctx, const char *tmp), void *ctx, int *slot) {
  int e = EEXIST;
  for (unsigned i = 0; i < tries; i++) {
    unsigned n = counter ? __atomic_fetch_add(counter, 1u, __ATOMIC_RELAXED) : i;
    if (rf__tmp_name(dest, n, tmp, len) != 0) return ENAMETOOLONG;
    sigset_t old; /* a signal between creating and registering it would leave it */
    if (rf__tmp_begin(&old) != 0) return EINTR;
    int made = create(ctx, tmp) == 0;
    e = errno;
    if (made) *slot = rf__tmp_register(tmp);
    rf__tmp_end(&old);
    if (made) return 0;
    if (e != EEXIST) return e;
  }
  return e;
}

/* The temporary is created exclusively ("x": O_EXCL), so a stale file or a
 * planted symlink of the same name is never written through; a name that
 * exists is skipped for the next. */
/* rf__tmp_create's step for a stdio output: a new file, never an old one. */
static int create_stdio(void *ctx, const char *tmp) {
  rf__out *o = ctx;
  o->f = sys.fopen(tmp, "wbx");
  return o->f ? 0 : -1;
}

rf_status rf__out_open(rf__out *o, const char *path, char *errbuf, size_t errlen) {
  static unsigned counter;
  rf__out_kind_t kind;
  unsigned mode;
  rf_status st;
  memset(o, 0, sizeof *o);
  o->slot = -1;
  o->path = rf__out_resolve(path);
  if (!o->path) {
    int e = errno;
    out_reset(o);
    if (e == ELOOP) return rf__errf(errbuf, errlen, RF_EWRITE, "%s: cannot create: %s", path, strerror(e));
    return rf__errf(errbuf, errlen, RF_ENOMEM, "%s: out of memory", path);
  }
  if ((st = rf__out_kind(o->path, path, &kind, &mode, errbuf, errlen)) != RF_OK) {
    out_reset(o);
    return st;
  }
  if (kind == RF__OUT_IN_PLACE) {
    int fd = rf__open_in_place(o->path);
    if (fd >= 0 && !(o->f = fdopen(fd, "wb"))) close(fd);
    if (!o->f) {
      int e = errno;
      out_reset(o);
      return rf__errf(errbuf, errlen, RF_EWRITE, "%s: cannot write: %s", path,
                      e == EPIPE ? "no process reads the FIFO" : strerror(e));
    }
    return RF_OK;
  }
  size_t len = strlen(o->path) + 40;
  if (!(o->tmp = rf__malloc(len))) {
    out_reset(o);
    return rf__errf(errbuf, errlen, RF_ENOMEM, "%s: out of memory", path);
  }
  int e = rf__tmp_create(o->path, 100, &counter, o->tmp, len, create_stdio, o, &o->slot);
  if (e != 0 || !o->f) {
    out_reset(o);
    return rf__errf(errbuf, errlen, RF_EWRITE, "%s: cannot create: %s", path, strerror(e));
  }
  if (kind == RF__OUT_REPLACE && fileno(o->f) >= 0) (void)fchmod(fileno(o->f), (mode_t)mode);
  return RF_OK;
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

rf_status rf__out_commit(rf__out *o, const char *name, char *errbuf, size_t errlen) {
  FILE *f = o->f;
  int e = ferror(f) ? EIO : 0;
  o->f = NULL;
  errno = 0;
  if (fflush(f) != 0 && !e) e = errno ? errno : EIO;
  if (!o->tmp) { /* in place: a device or a pipe, nothing to sync or rename */
    if (fclose(f) != 0 && !e) e = errno ? errno : EIO;
  } else {
    if (sys.fsync(fileno(f)) != 0 && errno != EINVAL && !e) e = errno ? errno : EIO;
    if (sys.fclose(f) != 0 && !e) e = errno ? errno : EIO;
    if (!e && sys.rename(o->tmp, o->path) == 0) {
      sync_parent(o->path);
    } else {
      if (!e) e = errno ? errno : EIO;
      sys.unlink(o->tmp);
    }
  }
  out_reset(o);
  if (!e) return RF_OK;
  errno = e;
  return rf__errf(errbuf, errlen, RF_EWRITE, "%s: cannot write: %s", name, strerror(e));
}

void rf__out_abort(rf__out *o) {
  int e = errno;
  if (o->f) (o->tmp ? sys.fclose : fclose)(o->f);
  if (o->tmp) sys.unlink(o->tmp);
  out_reset(o);
  errno = e;
}

rf_status rf__write_atomic(const char *path, rf__put_fn put, void *ctx, char *errbuf,
                           size_t errlen) {
  rf__out o;
  rf_status st = rf__out_open(&o, path, errbuf, errlen);
  if (st != RF_OK) return st;
  if ((st = put(o.f, ctx, errbuf, errlen)) != RF_OK) {
    rf__out_abort(&o);
    return st;
  }
  return rf__out_commit(&o, path, errbuf, errlen);
}

rf_status rf_output_check(const char *path, char *errbuf, size_t errlen) {
  rf__out_kind_t kind;
  unsigned mode;
  rf_status st;
  if (!path || !*path) return rf__errf(errbuf, errlen, RF_EINVAL, "no output path");
  char *p = rf__out_resolve(path);
  if (!p) {
    if (errno == ELOOP)
      return rf__errf(errbuf, errlen, RF_EWRITE, "%s: cannot create: %s", path, strerror(ELOOP));
    return rf__errf(errbuf, errlen, RF_ENOMEM, "%s: out of memory", path);
  }
  if ((st = rf__out_kind(p, path, &kind, &mode, errbuf, errlen)) != RF_OK) {
    free(p);
    return st;
  }
  if (kind == RF__OUT_IN_PLACE) {
    free(p);
    return RF_OK;
  }
  const char *slash = strrchr(p, '/');
  const char *base = slash ? slash + 1 : p;
  char *dir = strdup(slash ? p : ".");
  int e = 0;
  if (!dir) {
    free(p);
    return rf__errf(errbuf, errlen, RF_ENOMEM, "%s: out of memory", path);
  }
  if (slash) dir[slash == p ? 1 : slash - p] = '\0';
  struct stat st_dir;
  char tmp[64];
  long name_max = pathconf(dir, _PC_NAME_MAX);
  if (stat(dir, &st_dir) != 0) e = errno;
  else if (!S_ISDIR(st_dir.st_mode)) e = ENOTDIR;
  else if (access(dir, W_OK | X_OK) != 0) e = errno;
  else if (!*base || (name_max > 0 && strlen(base) > (size_t)name_max)) e = *base ? ENAMETOOLONG : EISDIR;
  else if (name_max > 0 && rf__tmp_name("", 4294967295u, tmp, sizeof tmp) == 0 &&
           strlen(tmp) > (size_t)name_max)
    e = ENAMETOOLONG;
  free(dir);
  free(p);
  if (e) return rf__errf(errbuf, errlen, RF_EWRITE, "%s: cannot create: %s", path, strerror(e));
  return RF_OK;
}
