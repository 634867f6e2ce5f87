#include "readers/readers.h"
#include "rf_internal.h"
rf_status rf__zarr_open(const char *path, const rf_read_hints *hints, rf__slabsrc *src,
                        char *errbuf, size_t errlen) {
  (void)hints, (void)src;
  return rf__errf(errbuf, errlen, RF_EFORMAT, "%s: Zarr: not yet", path);
}
