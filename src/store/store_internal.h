/* Internal declarations of the disk back-end (rf__store names), shared by its
 * files: the on-disk layout (docs/brick-store.md), the system-call seam and
 * the one routine that turns a stored frame back into floats. */
#ifndef RAYFRONT_STORE_INTERNAL_H
#define RAYFRONT_STORE_INTERNAL_H

#include <pthread.h>
#include <stddef.h>
#include <stdint.h>

#include "rayfront/store.h"
#include "rf_internal.h"

#define RF__STORE_MAGIC "\x89RFB\r\n\x1a\n"
#define RF__STORE_MAGIC_LEN 8
#define RF__STORE_HEADER_SIZE 128
#define RF__STORE_HEADER_CRC_AT 124
#define RF__STORE_ENTRY_SIZE 40
#define RF__STORE_ZSTD 1

/* The decoded header (all fields, checked or not). */
typedef struct rf__store_header {
  uint32_t version;
  uint32_t header_size;
  uint32_t dtype;
  uint32_t cell;
  uint32_t ghost;
  uint32_t compression;
  int32_t level;
  uint32_t ncells[3];
  int64_t dims[3];
  double spacing[3];
  uint64_t cells_total;
  uint64_t index_offset;
  uint64_t file_size;
  uint32_t levels;   /* offset 120: version 2, levels (1..32); version 1, flags (0) */
} rf__store_header;

/* One index entry: where a cell's frame is and what it must decode to. */
typedef struct rf__store_entry {
  uint64_t offset;
  uint64_t csize;
  uint64_t rsize;
  float lo, hi;
  uint32_t crc;
  uint32_t flags;
} rf__store_entry;

/* Layout: header, index (entries + a 4-byte CRC), then the frames. */
static inline uint64_t rf__store_index_bytes(uint64_t cells) {
  return cells * RF__STORE_ENTRY_SIZE + 4;
}

/* format.c */
void rf__store_header_encode(const rf__store_header *h, uint8_t out[RF__STORE_HEADER_SIZE]);
void rf__store_header_decode(const uint8_t in[RF__STORE_HEADER_SIZE], rf__store_header *h);
void rf__store_entry_encode(const rf__store_entry *e, uint8_t out[RF__STORE_ENTRY_SIZE]);
void rf__store_entry_decode(const uint8_t in[RF__STORE_ENTRY_SIZE], rf__store_entry *e);
uint32_t rf__store_crc(const void *p, size_t n);
/* The CRC of A followed by B, from A's CRC, B's CRC and B's length (so the
 * index's CRC can be made from its layers' as they are written). */
uint32_t rf__store_crc_combine(uint32_t crc_a, uint32_t crc_b, uint64_t len_b);
/* Native little-endian values <-> floats (exact for every rf_dtype). */
void rf__store_to_native(rf_dtype t, const float *src, size_t n, uint8_t *dst);
void rf__store_from_native(rf_dtype t, const uint8_t *src, size_t n, float *dst);
/* min/max of n native values, bit-identical to rf_values_minmax on their
 * floats, but fast on integer cells. */
void rf__store_native_minmax(rf_dtype t, const uint8_t *src, size_t n, float *lo, float *hi);
/* Bitwise equality, so NaN == NaN and -0 != +0. */
int rf__store_same_float(float a, float b);

/* levels.c: one plane of the next level from planes a and b (nx x ny voxels
 * of type t, native order) into out ((nx+1)/2 x (ny+1)/2): the 2x2x2 box
 * mean, indices past the end clamped. */
/* Level L's grid from level 0's (rf_level_info), cut with the same cell
 * edge (the light's coarser levels). */
rf_status rf__level_grid(const rf_grid *g0, int level, rf_grid *out);
/* The next level of a volume plane by plane (levels.c): get copies this
 * level's plane z (dims[0] x dims[1] voxels) into buf, put takes the next
 * level's plane z, in ascending z. RF_ENOMEM if three planes do not fit. */
typedef void (*rf__plane_get)(void *user, int64_t z, void *buf);
typedef void (*rf__plane_put)(void *user, int64_t z, const void *plane);
rf_status rf__level_planes(rf_dtype t, const int64_t dims[3], rf__plane_get get,
                           rf__plane_put put, void *user);
void rf__level_down(rf_dtype t, const void *a, const void *b, int64_t nx, int64_t ny,
                    void *out);

/* sysio.c: the seam, with every member filled in. */
void rf__store_io_resolve(const rf_store_io *in, rf_store_io *out);
/* Read n bytes at off, retrying EINTR and short reads; *calls counts the
 * pread calls. Returns the bytes read (< n only at end of file) or -1. */
ssize_t rf__store_pread_full(const rf_store_io *io, int fd, void *buf, size_t n, uint64_t off,
                            uint64_t *calls);
/* Write n bytes at off; 0 or -1 (errno set). */
int rf__store_pwrite_full(const rf_store_io *io, int fd, const void *buf, size_t n,
                         uint64_t off);

/* store.c: what a reader thread reuses between cells. */
typedef struct rf__store_scratch {
  uint8_t *frame;  /* max_frame_bytes */
  uint8_t *raw;    /* one native cell */
  void *dctx;      /* ZSTD_DCtx */
  size_t bytes;
} rf__store_scratch;

rf_status rf__store_scratch_init(const rf_store *d, rf__store_scratch *s);
void rf__store_scratch_free(rf__store_scratch *s);
/* The store's own scratch for a one-cell read, held until given back; NULL
 * when another read holds it (or it cannot be made): use a scratch of your
 * own then. */
rf__store_scratch *rf__store_take_scratch(rf_store *d);
void rf__store_give_scratch(rf_store *d);
/* Read, check and decode a cell into dst. calls and bytes count I/O. errbuf
 * receives the line on failure. io_s and decode_s (may be NULL) receive the
 * time spent. */
rf_status rf__store_load_cell(rf_store *d, rf__store_scratch *s, int64_t cell, float *dst,
                             uint64_t *calls, uint64_t *bytes, double *io_s,
                             double *decode_s, char *errbuf, size_t errlen);
/* The same into dst in the store's own type (rf__store_raw_bytes of it),
 * decoded in place: no float copy. */
rf_status rf__store_load_cell_native(rf_store *d, rf__store_scratch *s, int64_t cell, void *dst,
                                    uint64_t *calls, uint64_t *bytes, double *io_s,
                                    double *decode_s, char *errbuf, size_t errlen);
/* Record the first error of a provider on the store. */
void rf__store_note_error(rf_store *d, const char *line);
int rf__store_fd(const rf_store *d);
const char *rf__store_path(const rf_store *d);
/* A store's header alone (its levels' geometry, rf_store_get_level_info's
 * dims and spacing): no index is read, so no cell can be loaded. */
rf_status rf__store_open_header(rf_store **out, const char *path, char *errbuf, size_t errlen);
/* Level `level` of the same file as d, opened on first demand with d's I/O
 * and shared by every caller (thread-safe); d owns it and closes it. */
rf_status rf__store_sibling(rf_store *d, int level, rf_store **out, char *errbuf, size_t errlen);
const rf_store_io *rf__store_io(const rf_store *d);
const rf__store_entry *rf__store_entry_at(const rf_store *d, int64_t cell);
rf_dtype rf__store_dtype(const rf_store *d);
size_t rf__store_raw_bytes(const rf_store *d);

#endif
