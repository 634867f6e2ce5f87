/* Fuzz target: plane-by-plane reading (rf_volume_slabs_*) against the whole
 * read (rf_volume_read) of the same file, for every reader: byte 0 picks the
 * file name as in fuzz_volume, byte 1 raw hints and the slab height (1 to 8
 * planes). Whenever both succeed they must agree to the byte, shape, type and
 * spacing included; a failure must leave no object and one error line. */
#include "fuzz_util.h"

#include "rayfront/rayfront.h"

/* All planes through slabs of nz, into one buffer (NULL on any failure). */
static uint8_t *read_slabs(rf_volume_slabs *s, int nz, size_t *bytes) {
  const rf_volume_info *in = rf_volume_slabs_info(s);
  size_t plane = (size_t)(in->dims[0] * in->dims[1]) * rf_dtype_size(in->dtype);
  *bytes = plane * (size_t)in->dims[2];
  uint8_t *all = malloc(*bytes ? *bytes : 1);
  char err[512];
  if (!all) abort();
  for (int64_t z = 0; z < in->dims[2];) {
    int64_t n = in->dims[2] - z < nz ? in->dims[2] - z : nz;
    err[0] = '\0';
    if (rf_volume_slabs_read(s, n, all + (size_t)z * plane, err, sizeof err) != RF_OK) {
      if (!err[0]) abort();
      free(all);
      return NULL;
    }
    z += n;
    if (rf_volume_slabs_next_z(s) != z) abort();
  }
  return all;
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
  rf_read_hints h;
  if (size < 2) return 0;
  int nz = 1 + ((data[0] >> 4) & 7);
  const char *name = fuzz_volume_input(&data, &size, &h);
  const char *path = fuzz_write(name, data, size);
  rf_volume *v = NULL;
  rf_volume_slabs *s = NULL;
  char err[512] = "";
  rf_status a = rf_volume_read(path, &h, &v, err, sizeof err);
  if (a != RF_OK && (v || !err[0])) abort();
  err[0] = '\0';
  rf_status b = rf_volume_slabs_open(path, &h, &s, err, sizeof err);
  if (b != RF_OK && (s || !err[0])) abort();
  if (a == RF_OK && b == RF_OK) {
    const rf_volume_info *iv = rf_volume_get_info(v), *is = rf_volume_slabs_info(s);
    if (memcmp(iv->dims, is->dims, sizeof iv->dims) || iv->dtype != is->dtype ||
        memcmp(iv->spacing, is->spacing, sizeof iv->spacing))
      abort();
    size_t bytes = 0;
    uint8_t *all = read_slabs(s, nz, &bytes);
    if (all && memcmp(all, rf_volume_cdata(v), bytes) != 0) abort();
    free(all);
  }
  rf_volume_slabs_close(&s);
  rf_volume_close(&v);
  return 0;
}
