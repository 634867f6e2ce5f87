/* The two helpers every library of the project compiles in (librayfront
 * and librayfront-mpi, each its own hidden copy): an error line into a
 * caller's buffer, and the monotonic clock. */
#include <stdarg.h>
#include <stdio.h>
#include <time.h>

#include "rf_internal.h"

rf_status rf__errf(char *errbuf, size_t errlen, rf_status s, const char *fmt, ...) {
  if (errbuf && errlen > 0) {
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(errbuf, errlen, fmt, ap);
    va_end(ap);
  }
  return s;
}

double rf__now(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}
