/* Fault injection for tests, through the library's system-call seam
 * (rf__sys_set, src/rf_internal.h): a failing allocator (the N-th call fails)
 * and output files whose writes fail with ENOSPC or EIO after a byte budget
 * (a fopencookie stream over the real temporary file), or whose fsync,
 * fclose, rename or fopen fail. Plus small helpers to check that a failed
 * write left nothing behind. One plan at a time, process-wide; counters are
 * atomic because the disk writer allocates on its threads. */
#ifndef RF_TEST_FAULT_H
#define RF_TEST_FAULT_H

#ifndef _GNU_SOURCE
#define _GNU_SOURCE /* fopencookie */
#endif
#include <dirent.h>
#include <errno.h>
#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/types.h>
#include <unistd.h>

#include "rf_internal.h"

typedef struct fault_plan {
  long alloc_fail_at;     /* 1-based allocation that fails (and every later one if
                             alloc_sticky); 0 = never */
  int alloc_sticky;
  long write_budget;      /* bytes a file accepts before writes fail; -1 = no limit */
  int write_errno;        /* ENOSPC, EIO, ... */
  int fsync_errno;        /* 0 = succeed */
  int close_errno;
  int rename_errno;
  int fopen_errno;
} fault_plan;

static fault_plan fault_cur;
static atomic_long fault_allocs;  /* allocations seen since fault_install */
static atomic_long fault_failed;  /* faults actually injected */

static inline int fault_alloc_fails(void) {
  long n = atomic_fetch_add(&fault_allocs, 1) + 1;
  if (fault_cur.alloc_fail_at <= 0) return 0;
  if (n == fault_cur.alloc_fail_at || (fault_cur.alloc_sticky && n > fault_cur.alloc_fail_at)) {
    atomic_fetch_add(&fault_failed, 1);
    return 1;
  }
  return 0;
}

static void *fault_malloc(size_t n) { return fault_alloc_fails() ? NULL : malloc(n); }
static void *fault_calloc(size_t n, size_t s) { return fault_alloc_fails() ? NULL : calloc(n, s); }
static void *fault_realloc(void *p, size_t n) {
  return fault_alloc_fails() ? NULL : realloc(p, n);
}

typedef struct fault_cookie {
  FILE *real;
  long written;
} fault_cookie;

static inline ssize_t fault_ck_write(void *c, const char *buf, size_t n) {
  fault_cookie *k = c;
  size_t ok = n;
  if (fault_cur.write_budget >= 0) {
    long room = fault_cur.write_budget - k->written;
    ok = room <= 0 ? 0 : (size_t)room < n ? (size_t)room : n;
  }
  if (ok > 0 && fwrite(buf, 1, ok, k->real) != ok) return -1;
  k->written += (long)ok;
  if (ok == 0) {
    atomic_fetch_add(&fault_failed, 1);
    errno = fault_cur.write_errno ? fault_cur.write_errno : ENOSPC;
    return -1;
  }
  /* A short write: glibc does not come back for the rest, it reports the
   * stream failed with errno as it stands, so set the cause now. */
  if (ok < n) errno = fault_cur.write_errno ? fault_cur.write_errno : ENOSPC;
  return (ssize_t)ok;
}

static inline int fault_ck_close(void *c) {
  fault_cookie *k = c;
  int r = fclose(k->real);
  free(k);
  if (fault_cur.close_errno) {
    atomic_fetch_add(&fault_failed, 1);
    errno = fault_cur.close_errno;
    return -1;
  }
  return r;
}

static FILE *fault_fopen(const char *path, const char *mode) {
  if (fault_cur.fopen_errno) {
    atomic_fetch_add(&fault_failed, 1);
    errno = fault_cur.fopen_errno;
    return NULL;
  }
  FILE *real = fopen(path, mode);
  if (!real) return NULL;
  fault_cookie *k = calloc(1, sizeof *k);
  if (!k) return fclose(real), NULL;
  k->real = real;
  cookie_io_functions_t io = {NULL, fault_ck_write, NULL, fault_ck_close};
  FILE *f = fopencookie(k, mode, io);
  if (!f) fclose(real), free(k);
  return f;
}

/* fileno() of a cookie stream is -1: the real file is flushed at close. */
static inline int fault_fsync(int fd) {
  if (fault_cur.fsync_errno) {
    atomic_fetch_add(&fault_failed, 1);
    errno = fault_cur.fsync_errno;
    return -1;
  }
  return fd < 0 ? 0 : fsync(fd);
}

static inline int fault_rename(const char *a, const char *b) {
  if (fault_cur.rename_errno) {
    atomic_fetch_add(&fault_failed, 1);
    errno = fault_cur.rename_errno;
    return -1;
  }
  return rename(a, b);
}

static inline void fault_plan_none(fault_plan *p) {
  memset(p, 0, sizeof *p);
  p->write_budget = -1;
}

/* Install plan p, counters from zero; NULL: back to the C library, with the
 * counters of the last plan kept for fault_injected. */
static inline void fault_install(const fault_plan *p) {
  if (!p) {
    fault_plan_none(&fault_cur);
    rf__sys_set(NULL);
    return;
  }
  atomic_store(&fault_allocs, 0);
  atomic_store(&fault_failed, 0);
  fault_cur = *p;
  rf__sys s = {fault_fopen, fault_fsync, NULL, fault_rename, NULL,
               fault_malloc, fault_calloc, fault_realloc};
  rf__sys_set(&s);
}

static inline long fault_injected(void) { return atomic_load(&fault_failed); }
static inline long fault_alloc_count(void) { return atomic_load(&fault_allocs); }

/* The number of entries in dir (not . and ..); names[] gets the first. */
static inline int fault_dir_entries(const char *dir, char *first, size_t len) {
  DIR *d = opendir(dir);
  int n = 0;
  struct dirent *e;
  if (first && len) first[0] = '\0';
  if (!d) return -1;
  while ((e = readdir(d))) {
    if (!strcmp(e->d_name, ".") || !strcmp(e->d_name, "..")) continue;
    if (n++ == 0 && first) snprintf(first, len, "%s", e->d_name);
  }
  closedir(d);
  return n;
}

static inline void fault_rm_rf(const char *dir) {
  char cmd[700];
  snprintf(cmd, sizeof cmd, "rm -rf '%s'", dir);
  if (system(cmd) != 0) fprintf(stderr, "cannot remove %s\n", dir);
}

#endif
