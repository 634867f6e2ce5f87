/* Shared by the fuzz targets: one private scratch directory per process
 * (on /dev/shm when it exists, so the per-input file costs no disk I/O) and
 * a helper that writes an input there under a chosen name. Every target
 * defines LLVMFuzzerTestOneInput; standalone.c drives the same function over
 * the corpus in the ordinary test suite. */
#ifndef RF_FUZZ_UTIL_H
#define RF_FUZZ_UTIL_H

#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "rayfront/rayfront.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

static char fuzz_dir[256];

static inline void fuzz_cleanup(void) {
  if (!fuzz_dir[0]) return;
  char cmd[300];
  snprintf(cmd, sizeof cmd, "rm -rf '%s'", fuzz_dir);
  if (system(cmd) != 0) fprintf(stderr, "fuzz: cannot remove %s\n", fuzz_dir);
}

static inline const char *fuzz_scratch(void) {
  if (fuzz_dir[0]) return fuzz_dir;
  const char *base = access("/dev/shm", W_OK) == 0 ? "/dev/shm" : getenv("TMPDIR");
  snprintf(fuzz_dir, sizeof fuzz_dir, "%s/rf-fuzz-XXXXXX", base ? base : "/tmp");
  if (!mkdtemp(fuzz_dir)) {
    perror("fuzz: mkdtemp");
    abort();
  }
  atexit(fuzz_cleanup);
  return fuzz_dir;
}

/* Write data to SCRATCH/name and return the path (static storage). */
static inline const char *fuzz_write(const char *name, const uint8_t *data, size_t size) {
  static char path[512];
  snprintf(path, sizeof path, "%s/%s", fuzz_scratch(), name);
  FILE *f = fopen(path, "wb");
  if (!f || (size && fwrite(data, 1, size, f) != size) || fclose(f) != 0) {
    perror(path);
    abort();
  }
  return path;
}

/* A NUL-terminated copy (caller frees). */
static inline char *fuzz_string(const uint8_t *data, size_t size) {
  char *s = malloc(size + 1);
  if (!s) abort();
  memcpy(s, data, size);
  s[size] = '\0';
  return s;
}

/* 1 if any byte of the input names a path the parser would open outside the
 * scratch directory as a JSON file ("file:" or ".json"): /dev/stdin or a FIFO
 * there would block the fuzzer, which is not a bug of the parser. */
static inline int fuzz_names_file(const uint8_t *data, size_t size) {
  for (size_t i = 0; i + 5 <= size; i++)
    if (!memcmp(data + i, "file:", 5) || !memcmp(data + i, ".json", 5)) return 1;
  return 0;
}

/* The volume targets' inputs: byte 0 picks the file name (so extension-based
 * probes and the raw fallback are reached), byte 1 optional raw hints (dims
 * from its low bits: at most 16^3 voxels); *data and *size move past them.
 * NULL if the input is shorter than that. */
static inline const char *fuzz_volume_input(const uint8_t **data, size_t *size, rf_read_hints *h) {
  static const char *const names[] = {"in.nrrd", "in.nhdr",   "in.raw", "in.nii",
                                      "in.mhd",  "in.mha",    "in.hdr", "in.dat",
                                      "in.rfb",  "in.nii.gz", "in.img", "in.hdr.gz",
                                      "in.NRRD", "in.MHA",    "in",     "in.gz"};
  rf_read_hints_default(h);
  if (*size < 2) return NULL;
  const char *name = names[(*data)[0] & 15];
  uint8_t hb = (*data)[1];
  *data += 2, *size -= 2;
  if (hb & 1) {
    h->have_dims = 1;
    h->dims[0] = 1 + ((hb >> 1) & 7);
    h->dims[1] = 1 + ((hb >> 4) & 7);
    h->dims[2] = 1 + (*size & 15);
  }
  if (hb & 0x80) {
    h->have_dtype = 1;
    h->dtype = (rf_dtype)(1 + (*size >> 4) % 4);
  }
  return name;
}

/* rf_volume_read of path: a volume read must be consistent; a failure
 * leaves no volume and a message. */
static inline void fuzz_read_volume(const char *path, const rf_read_hints *h) {
  rf_volume *v = NULL;
  char err[512];
  rf_status s = rf_volume_read(path, h, &v, err, sizeof err);
  if (s == RF_OK) {
    if (rf_volume_info_check(rf_volume_get_info(v)) != RF_OK) abort();
    double lo, hi;
    rf_volume_minmax(v, &lo, &hi);
  } else if (v || !err[0]) {
    abort();
  }
  rf_volume_close(&v);
}

#endif
