/* The out-of-core disk provider over a brick store (rayfront/store.h).
 *
 * A disk provider instance belongs to one worker, like every provider; the
 * open store it reads is shared by every worker's instance and must outlive
 * them.
 */
#ifndef RAYFRONT_DISK_H
#define RAYFRONT_DISK_H

#include "rayfront/rayfront.h"
#include "rayfront/store.h"

/* ------------------------------------------------------------------------
 * The provider: no home cells; each requested cell is read (pread) and
 * decompressed by the instance's I/O threads straight into the engine's
 * slot. The instance holds one compressed frame and one native cell per I/O
 * thread beyond the engine's slots (counters.extra_bytes).
 */
typedef struct rf_disk_config {
  rf_store *store;        /* borrowed; shared by every worker's provider */
  int io_threads;        /* I/O threads of this instance (2); 1..64 */
  int drop_after_read;   /* posix_fadvise DONTNEED each frame after reading it */
  char reserved[32];
} rf_disk_config;

RF_API void rf_disk_config_default(rf_disk_config *c);

RF_API extern const rf_provider_methods rf_disk_methods;

/* Disk-specific figures of one provider instance:
 * rf_provider_control(p, RF_PROVIDER_CTL_BACKEND_STATS, &stats). */
typedef struct rf_disk_provider_stats {
  int64_t peak_slots;        /* most slots requested and not yet released */
  int64_t peak_decoding;     /* most cells being decompressed at once */
  uint64_t scratch_bytes;    /* bytes of per-thread buffers */
  double io_s;               /* summed time of I/O threads in pread */
  double decode_s;           /* summed time decompressing and converting */
  uint64_t reserved[8];
} rf_disk_provider_stats;


#endif
