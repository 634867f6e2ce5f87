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
/* 1 if some part of [vlo, vhi] could be a range rf_tf_range_is_empty calls
 * empty (two neighbouring table entries over it with zero opacity): a
 * filter, where 0 means no sub-range of it is empty (tf.c). */
int rf__tf_range_may_hold_empty(const rf_tf *tf, float vlo, float vhi);
/* All that rf_tf_range_is_empty reads of a tf: two tfs with equal
 * signatures (memcmp) call the same value ranges empty (tf.c). */
typedef struct rf__tf_empty_sig {
  int32_t prepared;
  float lo, inv;
  int32_t nonzero[RF_TF_TABLE + 1];
} rf__tf_empty_sig;
void rf__tf_empty_sig_of(const rf_tf *tf, rf__tf_empty_sig *out);

/* The system-call and allocator seam (SQLite's aSyscall table): the calls
 * of the library's own output files (rf__out_*) and its allocations on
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

/* Output files. rf__out_open resolves path (symlinks followed) and decides:
 * a missing path or a regular file is written to a temporary beside it
 * (".tmp.PID.N", exclusive) that commit fsyncs and renames over it, keeping
 * a replaced file's mode; a character device or FIFO is written in place (a
 * FIFO that nobody reads is an error, never a wait); a directory, block
 * device or socket is refused with "PATH: cannot write: ...". While a
 * temporary exists its name is registered for rf_output_remove_temporaries.
 * commit: on failure the temporary is removed, nothing appears at path (an
 * existing file there is untouched) and the line says "NAME: cannot write:
 * ERRNO"; errno holds the first failure's cause. After the rename the
 * directory is fsynced (best effort). abort: close, remove the temporary. */
typedef struct rf__out {
  char *path; /* the destination, symlinks resolved */
  char *tmp;  /* the temporary; NULL when written in place */
  FILE *f;
  int slot;   /* in the temporaries' registry, or -1 */
} rf__out;
rf_status rf__out_open(rf__out *o, const char *path, char *errbuf, size_t errlen);
rf_status rf__out_commit(rf__out *o, const char *name, char *errbuf, size_t errlen);
void rf__out_abort(rf__out *o);

typedef enum rf__out_kind_t { RF__OUT_NEW, RF__OUT_REPLACE, RF__OUT_IN_PLACE } rf__out_kind_t;
/* What writing to path (already resolved) means; RF_EWRITE with the line
 * for a destination that is refused, naming name. *mode: a replaced file's
 * mode bits. */
rf_status rf__out_kind(const char *path, const char *name, rf__out_kind_t *kind, unsigned *mode,
                       char *errbuf, size_t errlen);
/* path with every symlink followed, malloc'ed; NULL (errno) on a loop or
 * out of memory. */
char *rf__out_resolve(const char *path);
/* Open a character device or FIFO for writing without blocking on a FIFO
 * nobody reads (then -1 with errno EPIPE). */
int rf__open_in_place(const char *path);
/* The temporary name for dest: its directory, then ".tmp.PID.N". -1 if it
 * does not fit in len. */
int rf__tmp_name(const char *dest, unsigned n, char *buf, size_t len);
/* Record a temporary for rf_output_remove_temporaries; returns the slot to
 * unregister (-1: not recorded). Async-signal-safe to read. */
int rf__tmp_register(const char *tmp);
/* Around creating a temporary and registering it: every signal blocked,
 * and rf_output_remove_temporaries waits for the section to end. -1 (errno
 * EINTR, nothing to undo) once a fatal signal's clean-up has begun. */
#include <signal.h>
int rf__tmp_begin(sigset_t *old);
void rf__tmp_end(const sigset_t *old);
void rf__tmp_unregister(int slot);
/* Create a fresh temporary for dest: names rf__tmp_name(dest, n) for n the
 * next of *counter (or 0, 1, ... if counter is NULL), up to tries of them,
 * until create(ctx, name) returns 0 or fails other than with EEXIST. The
 * one created is registered (its slot in *slot) inside rf__tmp_begin/end.
 * Returns 0, or the errno of the last failure. */
int rf__tmp_create(const char *dest, unsigned tries, unsigned *counter, char *tmp, size_t len,
                   int (*create)(void *ctx, const char *tmp), void *ctx, int *slot);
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

/* ---- cells as views (grid.c) ---- */
/* Range, float copy and packed copy of a cell box of D^3 voxels given as a
 * view (any type and strides). */
void rf__cell_minmax(const rf_cell_ref *c, int D, float *lo, float *hi);
/* The range of n values of type t, NaNs ignored; 0 (and lo > hi) if there is
 * none. rf_values_minmax_native is this with 0, 0 for none. */
int rf__values_range(rf_dtype t, const void *v, size_t n, float *lo, float *hi);
void rf__cell_to_float(const rf_cell_ref *c, int D, float *dst);
void rf__cell_pack(const rf_cell_ref *c, int D, void *dst);

/* A volume in one array padded by its border voxels, so that every cell of
 * a grid is a view into it, ghosts included (docs/design.md, "Cells in their
 * own type"): n[a] = ncells[a] E + 2G voxels per axis; padded voxel p is
 * volume voxel p - G clamped to the volume. Filled plane by plane
 * (rf__padded_put, straight from a slab reader), then rf__padded_finish
 * repeats the border planes. */
typedef struct rf__padded {
  void *data;
  rf_dtype dtype;
  size_t vs, bytes;
  int64_t n[3], rs, ps;
  int G;
} rf__padded;
rf_status rf__padded_init(rf__padded *p, const rf_grid *g, rf_dtype t);
/* shm: the volume came from this input at this level; where it is a brick
 * store whose pyramid has a coarser level in shm's cells, the light reads
 * that level from it instead of filtering the volume. */
struct rf_shm;
rf_status rf__shm_level_store(struct rf_shm *m, const char *path, int level);
void rf__padded_free(rf__padded *p);
/* Volume planes [z0, z0 + nz) (dims g->dims, x fastest) into the array. */
void rf__padded_put(rf__padded *p, const rf_grid *g, const void *planes, int64_t z0, int64_t nz);
void rf__padded_finish(rf__padded *p, const rf_grid *g);
/* Volume plane z (dims g->dims, x fastest) out of the array. */
void rf__padded_get(const rf__padded *p, const rf_grid *g, int64_t z, void *plane);
rf_cell_ref rf__padded_cell(const rf__padded *p, const rf_grid *g, int64_t cell);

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
