/* The front-to-back cell list (FTBL) of a view and its key function
 * (ftbl.c): the order in which the ray-front activates cells. */
#ifndef RAYFRONT_FTBL_H
#define RAYFRONT_FTBL_H

#include "ray.h"

int64_t rf__key(const rf__keyfn *kf, const int c[3]);
/* Smallest key over the whole grid and the number of key values (layers). */
void rf__key_range(const rf__keyfn *kf, const rf_grid *g, int64_t *kmin, int64_t *layers);

typedef struct rf__ftbl {
  int32_t *cells; /* front to back */
  int64_t n;
  int32_t *pos;   /* per grid cell: position in cells, -1 if absent */
  int64_t *key;   /* per position */
} rf__ftbl;

/* Build the list of the marked cells (mark[c] != 0) ordered by key, ties by
 * cell id. pos must hold cells_total entries. */
rf_status rf__ftbl_build(rf__ftbl *f, const rf_grid *g, const rf__keyfn *kf, const uint8_t *mark);
void rf__ftbl_free(rf__ftbl *f);

#endif
