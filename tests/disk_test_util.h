/* Helpers shared by the disk-provider tests: a scratch directory per test
 * program, stores written from small volumes, whole-file byte access. */
#ifndef RF_DISK_TEST_UTIL_H
#define RF_DISK_TEST_UTIL_H

#include <dirent.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "disk/rf_disk.h"
#include "rf_test_util.h"

/* A fresh directory under TMPDIR (or /tmp); the caller removes it. */
static inline char *rfd_tmpdir(const char *tag) {
  const char *base = getenv("TMPDIR");
  char *p = malloc(512);
  snprintf(p, 512, "%s/rf-%s-XXXXXX", base && *base ? base : "/tmp", tag);
  return mkdtemp(p) ? p : NULL;
}

static inline void rfd_rmtree(char *dir) {
  DIR *d = opendir(dir);
  struct dirent *e;
  char path[1024];
  while (d && (e = readdir(d))) {
    if (!strcmp(e->d_name, ".") || !strcmp(e->d_name, "..")) continue;
    snprintf(path, sizeof path, "%s/%s", dir, e->d_name);
    unlink(path);
  }
  if (d) closedir(d);
  rmdir(dir);
  free(dir);
}

/* Files in dir, "." and ".." excluded. */
static inline int rfd_count_files(const char *dir) {
  DIR *d = opendir(dir);
  struct dirent *e;
  int n = 0;
  while (d && (e = readdir(d)))
    if (strcmp(e->d_name, ".") && strcmp(e->d_name, "..")) n++;
  if (d) closedir(d);
  return n;
}

static inline uint8_t *rfd_read_file(const char *path, size_t *n) {
  FILE *f = fopen(path, "rb");
  uint8_t *b = NULL;
  long len;
  *n = 0;
  if (!f) return NULL;
  fseek(f, 0, SEEK_END);
  len = ftell(f);
  fseek(f, 0, SEEK_SET);
  b = malloc(len > 0 ? (size_t)len : 1);
  if (b && fread(b, 1, (size_t)len, f) != (size_t)len) {
    free(b);
    b = NULL;
  }
  fclose(f);
  *n = (size_t)len;
  return b;
}

static inline int rfd_write_file(const char *path, const void *b, size_t n) {
  FILE *f = fopen(path, "wb");
  if (!f) return -1;
  int ok = fwrite(b, 1, n, f) == n;
  return fclose(f) == 0 && ok ? 0 : -1;
}

/* Write vol to path with cell edge cell, level 3 and threads threads. */
static inline rf_status rfd_store(const char *path, const rf_volume *vol, int cell, int threads) {
  rf_store_writer_settings s;
  char err[512];
  rf_store_writer_settings_default(&s);
  s.cell = cell;
  s.threads = threads;
  rf_status st = rf_store_write_volume(path, vol, &s, err, sizeof err);
  if (st != RF_OK) fprintf(stderr, "rfd_store: %s\n", err);
  return st;
}

#endif
