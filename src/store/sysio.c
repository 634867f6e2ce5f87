/* The disk back-end's system-call seam: every open, pread, pwrite, fsync,
 * rename, unlink and fadvise of the store goes through an rf_store_io table
 * that a caller (a test) may fill with its own functions, SQLite-style but
 * per object rather than global. Missing members fall back to POSIX. Also
 * the full-length read and write loops (EINTR, short transfers).
 */
#include <errno.h>
#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include "store/store_internal.h"

static int sys_open(const char *path, int flags, mode_t mode) { return open(path, flags, mode); }

static int sys_fadvise(int fd, off_t off, off_t len, int advice) {
  return posix_fadvise(fd, off, len, advice);
}

void rf__store_io_resolve(const rf_store_io *in, rf_store_io *out) {
  rf_store_io def = {0};
  def.open = sys_open;
  def.close = close;
  def.pread = pread;
  def.pwrite = pwrite;
  def.fsync = fsync;
  def.fstat = fstat;
  def.rename = rename;
  def.unlink = unlink;
  def.fadvise = sys_fadvise;
  *out = def;
  if (!in) return;
  if (in->open) out->open = in->open;
  if (in->close) out->close = in->close;
  if (in->pread) out->pread = in->pread;
  if (in->pwrite) out->pwrite = in->pwrite;
  if (in->fsync) out->fsync = in->fsync;
  if (in->fstat) out->fstat = in->fstat;
  if (in->rename) out->rename = in->rename;
  if (in->unlink) out->unlink = in->unlink;
  if (in->fadvise) out->fadvise = in->fadvise;
}

ssize_t rf__store_pread_full(const rf_store_io *io, int fd, void *buf, size_t n, uint64_t off,
                            uint64_t *calls) {
  uint8_t *p = buf;
  size_t done = 0;
  while (done < n) {
    ssize_t r = io->pread(fd, p + done, n - done, (off_t)(off + done));
    if (calls) (*calls)++;
    if (r < 0 && errno == EINTR) continue;
    if (r < 0) return -1;
    if (r == 0) break; /* end of file */
    done += (size_t)r;
  }
  return (ssize_t)done;
}

int rf__store_pwrite_full(const rf_store_io *io, int fd, const void *buf, size_t n,
                         uint64_t off) {
  const uint8_t *p = buf;
  size_t done = 0;
  while (done < n) {
    ssize_t r = io->pwrite(fd, p + done, n - done, (off_t)(off + done));
    if (r < 0 && errno == EINTR) continue;
    if (r <= 0) {
      if (r == 0) errno = EIO;
      return -1;
    }
    done += (size_t)r;
  }
  return 0;
}
