/* State shared by the MPI provider's files (rf__mpi names). Nothing here is
 * public. mpi_load.c owns the rank's resident data (home cells, ranges),
 * mpi_fetch.c the message protocol, mpi_provider.c the methods table. */
#ifndef RF_MPI_INTERNAL_H
#define RF_MPI_INTERNAL_H

#include <stdint.h>

#include "mpi/rf_mpi.h"

/* Message tags on the provider's own communicator. */
enum {
  RF__MPI_TAG_REQ = 1,   /* one int64: the cell wanted */
  RF__MPI_TAG_DATA = 2,  /* cell_values voxels of the volume's type (bytes): the
                          * cell, in request order */
  RF__MPI_TAG_ERR = 3    /* empty: the peer could not serve the oldest request */
};

/* The state of one engine cache slot. */
enum {
  RF__MPI_FREE = 0,     /* nothing in flight */
  RF__MPI_WAITING = 1,  /* request sent, reply not yet received */
  RF__MPI_HELD = 2,     /* reply received, held back until `due` (latency) */
  RF__MPI_FAILED = 3    /* the home rank answered with an error */
};

/* One slot's fetch. Allocated once per slot and never moved, because the
 * request message is sent from `cell` while the fetch is in flight. */
typedef struct rf__mpi_fetch {
  int64_t cell;
  void *dst;           /* where the reply lands: the cell in the volume's type */
  float *fdst;         /* a float request: dst is `staging`, converted into fdst */
  void *staging;       /* allocated on the first float request of the slot */
  int state;
  int peer;
  int next;            /* next slot in the peer's FIFO, -1 at the end */
  double due;          /* earliest time the engine may see the data */
  double sent;         /* when the request went out (peer timeout) */
  MPI_Request sreq;    /* the request message's send */
} rf__mpi_fetch;

/* A coarser level of the volume, whole at every rank (mpi_levels.c). */
typedef struct rf__mpi_lvl {
  int ready;
  rf_grid grid;
  void *data;          /* the level's voxels, x fastest, in the volume's type, */
  struct rf_store *store; /* or the store level its cells are read from */
  float *lo, *hi;      /* its cells' value ranges */
} rf__mpi_lvl;

struct rf_mpi {
  MPI_Comm comm;       /* our duplicate */
  int rank, size;
  rf_grid grid;
  int32_t *home;       /* home rank of every cell */
  int64_t *local;      /* index into store of a home cell, -1 otherwise */
  rf_dtype dtype;      /* the volume's type: home cells and messages keep it */
  size_t cell_bytes;   /* grid.cell_values voxels of it */
  void *store;         /* the home cells, cell_bytes each */
  int64_t nhome;
  float *lo, *hi;      /* every cell's value range, ghosts included */
  double vlo, vhi;     /* the volume's value range */
  uint8_t identity[32];/* rf_volume_identity of the volume, equal on every rank */

  double latency_s;    /* added per fetch */
  double byte_s;       /* seconds per byte, 0 = unlimited */
  double link_free;    /* when the modelled incoming link is free again */

  rf__mpi_fetch **slots;  /* by slot number; NULL until first used */
  int nslots;
  int *fifo_head, *fifo_tail; /* per peer: in-flight slots, oldest first */
  int waiting, held, failed;  /* slots in each state */
  double next_due;            /* smallest `due` among held slots */
  double next_progress;       /* poll() enters MPI again from this time */
  unsigned npoll;             /* poll() calls, to read the clock every 8th */

  MPI_Request *sends;  /* replies in flight (buffers live in store) */
  int nsends, capsends;

  int spin;           /* waits yield instead of sleeping (a core per rank) */
  uint64_t messages, bytes_sent;
  /* The counters when the current render began (rf_mpi_restart): a peer that
   * starts the next render first may be served before this rank opens its
   * provider, and that traffic belongs to the next render. */
  uint64_t epoch_messages, epoch_bytes;
  int finished;
  double peer_timeout_s; /* 0: none */
  int peer_dead;         /* a peer timed out: no collective may be entered */
  char peer_msg[256];    /* which, for rf_mpi_render's errbuf */
  rf__mpi_lvl lv[RF_SHADOW_LEVEL_MAX + 1]; /* the light's levels, built on demand */
  char *store_path;    /* the volume is this brick store's level store_level (its */
  int store_level;     /* coarser levels are read from it), else NULL */
};

/* mpi_load.c: rf_mpi_agree over m's communicator, with the failing rank's
 * number put in front of its message. */
rf_status rf__mpi_agreed(rf_mpi *m, rf_status st, char *errbuf, size_t errlen);

/* mpi_load.c: the home table, local index and (empty) store of home cells
 * for m->grid. */
rf_status rf__mpi_alloc_home(rf_mpi *m, uint64_t seed);

/* mpi_store.c: 1 if path names a brick store (".rfb"); read the grid and
 * this rank's home cells (and their ranges) from it. */
int rf__mpi_is_store(const char *path);
rf_status rf__mpi_load_store(rf_mpi *m, const rf_mpi_settings *s, uint64_t dims[3],
                             char *errbuf, size_t errlen);

/* mpi_fetch.c */
/* A fetch of cell into slot: the reply lands in dst in the volume's type;
 * with fdst (a version-1 request) it is then converted into fdst. */
rf_status rf__mpi_request(rf_mpi *m, int64_t cell, int slot, void *dst, float *fdst);
/* The home cell as a packed view into the rank's store. */
const void *rf__mpi_home_data(const rf_mpi *m, int64_t cell);
rf_status rf__mpi_poll(rf_mpi *m, int *slots, int max, int *n);
rf_status rf__mpi_wait(rf_mpi *m, int *slots, int max, int *n);
void rf__mpi_free_fetch(rf_mpi *m);
/* RF_PROVIDER_CTL_LEVEL: level q->level built (collectively, the first
 * time) and checked against q->grid; its cells' ranges into q->lo, q->hi. */
rf_status rf__mpi_level(rf_mpi *m, rf_provider_level *q);
/* A cell of a built level, packed with its ghosts, into dst. */
rf_status rf__mpi_level_cell(const rf_mpi *m, int level, int64_t cell, void *dst);
void rf__mpi_level_free(rf__mpi_lvl *lv);

#endif
