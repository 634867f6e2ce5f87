/* Output files: what every writer of the library (PNG frames, the stats
 * JSON, NRRD volumes, brick stores) does with a destination path, a check
 * of a path before a long run, and the clean-up of a fatal signal.
 *
 * A destination that does not exist, or holds a regular file, is written
 * under a temporary name in its directory and renamed over it when complete
 * (a replaced file keeps its mode). A symlink is followed and its target
 * replaced that way. A character device or a FIFO is written in place (so
 * /dev/stdout and pipes work; a FIFO that no process reads is an error, not
 * a wait). A directory, a block device or a socket is refused.
 */
#ifndef RAYFRONT_OUTPUT_H
#define RAYFRONT_OUTPUT_H

#include <stddef.h>

#include "rayfront/export.h"
#include "rayfront/status.h"

#ifdef __cplusplus
extern "C" {
#endif

/* RF_OK if a writer could write path now: it is a destination of the kinds
 * above and, unless written in place, its directory exists and is writable
 * and the name fits. Otherwise RF_EWRITE with the line a writer would give
 * ("PATH: cannot write: Is a directory", "PATH: cannot create: No such
 * file or directory", ...). Nothing is created. */
RF_API rf_status rf_output_check(const char *path, char *errbuf, size_t errlen);

/* Remove every temporary file the library's writers have open in this
 * process. Async-signal-safe: for a SIGINT or SIGTERM handler, which should
 * then re-raise the signal. */
RF_API void rf_output_remove_temporaries(void);

#ifdef __cplusplus
}
#endif

#endif
