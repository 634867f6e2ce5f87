/* Fuzz target: every volume reader at once, through rf_volume_read. The
 * first byte picks the file name's extension (so extension-based probes and
 * the raw fallback are reached), the next bytes optional raw hints; the rest
 * is the file. New readers are covered as soon as rf_volume_read knows them
 * (their magic wins whatever the name). */
#include "fuzz_util.h"

#include "rayfront/rayfront.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
  rf_read_hints h;
  const char *name = fuzz_volume_input(&data, &size, &h);
  if (!name) return 0;
  fuzz_read_volume(fuzz_write(name, data, size), &h);
  return 0;
}
