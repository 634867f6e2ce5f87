/* Internal declarations shared between the library's files (rf__ names).
 * Nothing here is part of the public API. */
#ifndef RAYFRONT_INTERNAL_H
#define RAYFRONT_INTERNAL_H

#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <sys/stat.h>

#include "rayfront/rayfront.h"

#if defined(__GNUC__)
#define RF__PRINTF(a, b) __attribute__((format(printf, a, b)))
#define RF__LIKELY(x) __builtin_expect(!!(x), 1)
#define RF__UNLIKELY(x) __builtin_expect(!!(x), 0)
#else
#define RF__PRINTF(a, b)
#define RF__LIKELY(x) (x)
#define RF__UNLIKELY(x) (x)
#endif

/* Format one line of error text into errbuf (if not NULL) and return s. */
rf_status rf__errf(char *errbuf, size_t errlen, rf_status s, const char *fmt, ...)
    RF__PRINTF(4, 5);

/* Monotonic seconds. */
double rf__now(void);

/* The system-call and allocator seam (SQLite's aSyscall table): the calls
 * of the library's own output files (rf__atomic_*) and its allocations on
 * the writer and provider paths go through this table, so a test can inject
 * ENOSPC, EIO, a failing fsync or rename, or an allocation failure after N
 * calls, without linker tricks. The disk back-end has its own per-object
 * seam (rf_store_io); this one is process-wide and test-only: rf__sys_set may
 * only be called while no other thread is inside the library. A NULL table
 * restores the C library; a NULL member means the C library's function.
 * Memory from the allocators must be freeable with free(). */
typedef struct rf__sys {
  FILE *(*fopen)(const char *path, const char *mode);
  int (*fsync)(int fd);
  int (*fclose)(FILE *f);
  int (*rename)(const char *from, const char *to);
  int (*unlink)(const char *path);
  void *(*malloc)(size_t n);
  void *(*calloc)(size_t n, size_t size);
  void *(*realloc)(void *p, size_t n);
} rf__sys;

void rf__sys_set(const rf__sys *s);
void *rf__malloc(size_t n);
void *rf__calloc(size_t n, size_t size);
void *rf__realloc(void *p, size_t n);

/* Crash-safe output: open a temporary file beside path ("path.tmp.PID.N"),
 * write to *f, then commit (fflush, fsync, fclose, rename) or abort (fclose,
 * unlink). tmp must hold at least strlen(path) + 32 bytes. */
rf_status rf__atomic_open(const char *path, char *tmp, size_t tmplen, FILE **f);
/* commit: on failure the temporary is removed, nothing appears at path (an
 * existing file there is untouched) and errno holds the first failure's
 * cause. After the rename the directory is fsynced (best effort). */
rf_status rf__atomic_commit(const char *path, const char *tmp, FILE *f);
void rf__atomic_abort(const char *tmp, FILE *f);
/* The three together: path written crash-safely by put, which writes f and
 * on failure fills errbuf and returns the status. The other failures say
 * "PATH: out of memory", "PATH: cannot create: ERRNO" or "PATH: cannot
 * write: ERRNO"; nothing appears at path unless the whole write succeeded. */
typedef rf_status (*rf__put_fn)(FILE *f, void *ctx, char *errbuf, size_t errlen);
rf_status rf__write_atomic(const char *path, rf__put_fn put, void *ctx, char *errbuf,
                           size_t errlen);

/* What a file that is not a regular file is, for "PATH: not a regular file
 * (a FIFO)". Inputs are opened with O_NONBLOCK and checked with fstat before
 * anything is read, so a FIFO or a device never blocks a reader. */
static inline const char *rf__file_kind(mode_t mode) {
  if (S_ISDIR(mode)) return "a directory";
  if (S_ISFIFO(mode)) return "a FIFO";
  if (S_ISCHR(mode)) return "a character device";
  if (S_ISBLK(mode)) return "a block device";
  if (S_ISSOCK(mode)) return "a socket";
  return "a special file";
}

/* A spacing the readers accept (rayfront/volume.h), and the one message for
 * one they refuse: "PATH: spacing V (FIELD) is not a number in [MIN, MAX]",
 * the same words as rf-render's --spacing; field may be NULL. */
static inline int rf__spacing_ok(double v) { return v >= RF_SPACING_MIN && v <= RF_SPACING_MAX; }
static inline rf_status rf__spacing_error(char *errbuf, size_t errlen, const char *path,
                                          const char *field, double v) {
  return rf__errf(errbuf, errlen, RF_ERANGE, "%s: spacing %.15g%s%s%s is not a number in [%.15g, %.15g]",
                  path, v, field ? " (" : "", field ? field : "", field ? ")" : "", RF_SPACING_MIN,
                  RF_SPACING_MAX);
}

/* Overflow-checked size arithmetic: 0 on success, -1 on overflow. */
static inline int rf__mul_size(size_t a, size_t b, size_t *out) {
  if (a != 0 && b > SIZE_MAX / a) return -1;
  *out = a * b;
  return 0;
}

/* SplitMix64: a tiny, portable PRNG for seeded shuffles. */
static inline uint64_t rf__splitmix64(uint64_t *state) {
  uint64_t z = (*state += 0x9E3779B97F4A7C15ull);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

#endif
