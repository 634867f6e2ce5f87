/* Whole stores in one call, over the streaming writer: from a resident
 * volume, or from one of rf-gen's data sets generated a few planes at a time
 * (so a data set far larger than memory can be stored: the writer keeps at
 * most E + 2G planes and one layer of frames, this file a few more planes).
 */
#include <stdlib.h>
#include <unistd.h>

#include "store/store_internal.h"

rf_status rf_store_write_volume(const char *path, const rf_volume *vol,
                               const rf_store_writer_settings *s, char *errbuf, size_t errlen) {
  rf_store_writer *w = NULL;
  rf_status st;
  if (!vol) return rf__errf(errbuf, errlen, RF_EINVAL, "no volume");
  const rf_volume_info *info = rf_volume_get_info(vol);
  if ((st = rf_store_writer_open(&w, path, info, s, errbuf, errlen)) != RF_OK) return st;
  if ((st = rf_store_writer_put(w, rf_volume_cdata(vol), info->dims[2], errbuf, errlen)) == RF_OK)
    st = rf_store_writer_finish(w, errbuf, errlen);
  rf_store_writer_close(&w);
  return st;
}

/* Planes generated per rf_dataset_slab call, and per thread: small, so
 * the extra buffer (threads x GEN_PLANES planes) is a sliver of the
 * writer's own. The generator is far slower than compression, so the
 * writer's threads take turns generating: slabs are independent. */
#define GEN_PLANES 4

typedef struct gen_job {
  rf_dataset d;
  const int64_t *dims;
  int64_t z0, nz;
  uint8_t *out;
  rf_status st;
} gen_job;

static void *gen_thread(void *p) {
  gen_job *j = p;
  j->st = rf_dataset_slab(j->d, j->dims, j->z0, j->nz, j->out);
  return NULL;
}

/* Generate planes [z0, z0 + nz) into slab, GEN_PLANES per thread. */
static rf_status gen_chunk(rf_dataset d, const int64_t dims[3], int64_t z0, int64_t nz,
                           uint8_t *slab, size_t plane, int threads) {
  gen_job job[64] = {{0}};
  pthread_t tid[64];
  int n = 0, started[64] = {0};
  for (int64_t z = 0; z < nz && n < threads; z += GEN_PLANES, n++) {
    job[n] = (gen_job){d, dims, z0 + z, nz - z < GEN_PLANES ? nz - z : GEN_PLANES,
                       slab + (size_t)z * plane, RF_OK};
    if (n > 0) started[n] = pthread_create(&tid[n], NULL, gen_thread, &job[n]) == 0;
    if (n > 0 && !started[n]) gen_thread(&job[n]);
  }
  gen_thread(&job[0]);
  rf_status st = job[0].st;
  for (int i = 1; i < n; i++) {
    if (started[i]) pthread_join(tid[i], NULL);
    if (st == RF_OK) st = job[i].st;
  }
  return st;
}

static rf_status stream_dataset(rf_store_writer *w, rf_dataset d, const int64_t dims[3],
                                uint8_t *slab, size_t plane, int threads, char *errbuf,
                                size_t errlen) {
  rf_status st = RF_OK;
  int64_t chunk = (int64_t)threads * GEN_PLANES;
  for (int64_t z = 0; z < dims[2] && st == RF_OK; z += chunk) {
    int64_t nz = dims[2] - z < chunk ? dims[2] - z : chunk;
    st = gen_chunk(d, dims, z, nz, slab, plane, threads);
    if (st != RF_OK)
      return rf__errf(errbuf, errlen, st, "generating %s planes %lld..%lld: %s",
                      rf_dataset_name(d), (long long)z, (long long)(z + nz), rf_strerror(st));
    st = rf_store_writer_put(w, slab, nz, errbuf, errlen);
  }
  return st;
}

static int gen_threads(const rf_store_writer_settings *s) {
  long n = s && s->threads > 0 ? s->threads : sysconf(_SC_NPROCESSORS_ONLN);
  return n < 1 ? 1 : n > 64 ? 64 : (int)n;
}

rf_status rf_store_write_dataset(const char *path, rf_dataset d, const int64_t dims[3],
                                const rf_store_writer_settings *s, char *errbuf, size_t errlen) {
  rf_volume_info info = {.dtype = RF_DTYPE_UINT8, .spacing = {1, 1, 1}};
  rf_store_writer *w = NULL;
  uint8_t *slab = NULL;
  size_t xy, bytes;
  rf_status st;
  if (!dims) return rf__errf(errbuf, errlen, RF_EINVAL, "no dims");
  for (int a = 0; a < 3; a++) info.dims[a] = dims[a];
  if ((st = rf_store_writer_open(&w, path, &info, s, errbuf, errlen)) != RF_OK) return st;
  int threads = gen_threads(s);
  if (rf__mul_size((size_t)dims[0], (size_t)dims[1], &xy) ||
      rf__mul_size(xy, (size_t)threads * GEN_PLANES, &bytes) || !(slab = rf__malloc(bytes))) {
    st = rf__errf(errbuf, errlen, RF_ENOMEM, "%s: no memory for a slab", path);
    goto done;
  }
  if ((st = stream_dataset(w, d, dims, slab, xy, threads, errbuf, errlen)) == RF_OK)
    st = rf_store_writer_finish(w, errbuf, errlen);
done:
  free(slab);
  rf_store_writer_close(&w);
  return st;
}
