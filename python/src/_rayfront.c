/* rayfront._rayfront: the CPython binding over librayfront (linked in
 * statically), written against the limited API of Python 3.11 so one abi3
 * module serves every later CPython.
 *
 * What crosses the boundary: volumes come in through the buffer protocol
 * (any 3-D buffer of uint8, uint16, int16 or float32 in native byte order,
 * any strides); images and voxels go out as bytearrays filled in place,
 * which the Python layer wraps with numpy.frombuffer without a copy. The
 * pure-Python package (rayfront/__init__.py) checks and defaults the
 * keywords; this file maps them onto rf_renderer_settings and
 * rf_render_settings as rf-render does (tools/args.c, tools/output.c).
 *
 * Threads: every call that touches voxels or renders releases the GIL. A
 * render runs on a helper thread while the calling thread waits with the GIL
 * released, waking every POLL_MS to take the GIL, run the signal handlers
 * (Ctrl-C: rf_renderer_cancel, then KeyboardInterrupt once the workers have
 * stopped) and the progress callback. A Renderer object serialises its
 * renders with its own mutex, which also guards its cached transfer
 * function and float image.
 */
#define PY_SSIZE_T_CLEAN
#ifndef Py_LIMITED_API
#define Py_LIMITED_API 0x030B0000
#endif
#include <Python.h>

#include <errno.h>
#include <pthread.h>
#include <stdatomic.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include "rayfront/rayfront.h"

#define ERRLEN 1024
#define POLL_MS 25
#define SLAB_PLANES 32

/* ---- errors ---------------------------------------------------------- */

/* rayfront.Error and its subclasses by status, handed over by the Python
 * layer at import (_set_error_classes). */
static PyObject *error_base;
static PyObject *error_by_code; /* dict: int status -> class */

static PyObject *set_error_classes(PyObject *self, PyObject *args) {
  PyObject *base, *map;
  (void)self;
  if (!PyArg_ParseTuple(args, "OO!", &base, &PyDict_Type, &map)) return NULL;
  PyObject *old_base = error_base, *old_map = error_by_code;
  error_base = Py_NewRef(base);
  error_by_code = Py_NewRef(map);
  Py_XDECREF(old_base);
  Py_XDECREF(old_map);
  Py_RETURN_NONE;
}

/* Raise the class for st with message line (or the status's sentence):
 * str(e) is "line [RF_NAME]"; e.message, e.code and e.status hold the parts.
 * Returns NULL for the caller to return. */
static PyObject *raise_status(rf_status st, const char *line) {
  const char *msg = line && line[0] ? line : rf_strerror(st);
  PyObject *cls = NULL;
  if (error_by_code) {
    PyObject *key = PyLong_FromLong((long)st);
    if (!key) return NULL;
    cls = PyDict_GetItemWithError(error_by_code, key); /* borrowed */
    Py_DECREF(key);
    if (!cls && PyErr_Occurred()) return NULL;
  }
  if (!cls) cls = error_base ? error_base : PyExc_RuntimeError;
  PyObject *text = PyUnicode_FromFormat("%s [%s]", msg, rf_status_name(st));
  if (!text) return NULL;
  PyObject *exc = PyObject_CallFunctionObjArgs(cls, text, NULL);
  Py_DECREF(text);
  if (!exc) return NULL;
  PyObject *m = PyUnicode_DecodeFSDefault(msg), *code = PyLong_FromLong((long)st),
           *name = PyUnicode_FromString(rf_status_name(st));
  if (m && code && name && PyObject_SetAttrString(exc, "message", m) == 0 &&
      PyObject_SetAttrString(exc, "code", code) == 0 &&
      PyObject_SetAttrString(exc, "status", name) == 0) {
    PyErr_SetObject((PyObject *)Py_TYPE(exc), exc);
  }
  Py_XDECREF(m);
  Py_XDECREF(code);
  Py_XDECREF(name);
  Py_DECREF(exc);
  return NULL;
}

static PyObject *raise_einval(const char *line) { return raise_status(RF_EINVAL, line); }

/* ---- small helpers ----------------------------------------------------- */

static int online_cores(void) {
  long n = sysconf(_SC_NPROCESSORS_ONLN);
  return n < 1 ? 1 : n > 4096 ? 4096 : (int)n;
}

/* A (a, b, c) sequence of three numbers, or None (*have = 0): doubles into
 * dout, or with dout NULL integers into iout. */
static int triple(PyObject *o, double *dout, int64_t *iout, int *have) {
  *have = 0;
  if (o == Py_None) return 0;
  PyObject *t = PySequence_Tuple(o);
  if (!t) return -1;
  if (PyTuple_Size(t) != 3) {
    Py_DECREF(t);
    raise_einval(dout ? "expected three numbers" : "expected three integers");
    return -1;
  }
  for (Py_ssize_t i = 0; i < 3; i++) {
    PyObject *item = PyTuple_GetItem(t, i);
    int failed;
    if (dout) {
      dout[i] = PyFloat_AsDouble(item);
      failed = dout[i] == -1.0 && PyErr_Occurred();
    } else {
      long long v = PyLong_AsLongLong(item);
      failed = v == -1 && PyErr_Occurred();
      if (!failed) iout[i] = (int64_t)v;
    }
    if (failed) {
      Py_DECREF(t);
      return -1;
    }
  }
  Py_DECREF(t);
  *have = 1;
  return 0;
}

static int triple_d(PyObject *o, double out[3], int *have) { return triple(o, out, NULL, have); }

static int triple_i64(PyObject *o, int64_t out[3], int *have) { return triple(o, NULL, out, have); }

/* Read hints for a path: dims (X, Y, Z), dtype name, spacing (SX, SY, SZ);
 * each may be None. */
static int make_hints(PyObject *dims, PyObject *dtype, PyObject *spacing, rf_read_hints *h) {
  rf_read_hints_default(h);
  if (triple_i64(dims, h->dims, &h->have_dims) != 0) return -1;
  if (triple_d(spacing, h->spacing, &h->have_spacing) != 0) return -1;
  if (dtype != Py_None) {
    const char *name = PyUnicode_AsUTF8AndSize(dtype, NULL);
    if (!name) return -1;
    if (rf_dtype_parse(name, &h->dtype) != RF_OK) {
      char line[200];
      snprintf(line, sizeof line, "dtype '%.100s' is not one of uint8, uint16, int16, float32",
               name);
      raise_status(RF_EDTYPE, line);
      return -1;
    }
    h->have_dtype = 1;
  }
  return 0;
}

/* An array (anything with the buffer protocol but str and bytes, which are
 * paths). */
static int is_buffer(PyObject *o) {
  return !PyUnicode_Check(o) && !PyBytes_Check(o) && PyObject_CheckBuffer(o);
}

/* A path argument (str, bytes or os.PathLike) as a new bytes object. */
static PyObject *fs_path(PyObject *o) {
  PyObject *b = NULL;
  if (!PyUnicode_FSConverter(o, &b)) return NULL;
  return b;
}

/* ---- volumes through the buffer protocol -------------------------------- */

static int host_little(void) {
  const uint16_t one = 1;
  return *(const unsigned char *)&one == 1;
}

/* The voxel type of a buffer's struct format: native or explicit
 * little-endian on a little-endian host (and the converse on a big-endian
 * one) of B, H, h, f. A foreign byte order is refused by name. */
static int buffer_dtype(const Py_buffer *v, rf_dtype *out) {
  const char *f = v->format ? v->format : "B";
  char order = '@';
  if (*f && strchr("@=<>!", *f)) order = *f++;
  int foreign = host_little() ? (order == '>' || order == '!') : order == '<';
  if (foreign) {
    raise_einval("big-endian (byte-swapped) arrays are refused: convert with "
                 "a.astype(a.dtype.newbyteorder('='))");
    return -1;
  }
  rf_dtype t = 0;
  if (f[0] && !f[1]) {
    switch (f[0]) {
      case 'B': t = RF_DTYPE_UINT8; break;
      case 'H': t = RF_DTYPE_UINT16; break;
      case 'h': t = RF_DTYPE_INT16; break;
      case 'f': t = RF_DTYPE_FLOAT32; break;
      default: break;
    }
  }
  if (!t || (size_t)v->itemsize != rf_dtype_size(t)) {
    char line[200];
    snprintf(line, sizeof line,
             "voxel type (buffer format '%.20s') is not one of uint8, uint16, int16, float32",
             v->format ? v->format : "B");
    raise_status(RF_EDTYPE, line);
    return -1;
  }
  *out = t;
  return 0;
}

/* A 3-D buffer indexed [z, y, x], any strides. */
static int get_volume_buffer(PyObject *o, Py_buffer *v, rf_volume_info *info,
                             const double spacing[3]) {
  if (PyObject_GetBuffer(o, v, PyBUF_RECORDS_RO) != 0) return -1;
  if (v->ndim != 3) {
    char line[120];
    snprintf(line, sizeof line, "a volume array has 3 dimensions (z, y, x), not %d", v->ndim);
    PyBuffer_Release(v);
    raise_einval(line);
    return -1;
  }
  memset(info, 0, sizeof *info);
  if (buffer_dtype(v, &info->dtype) != 0) {
    PyBuffer_Release(v);
    return -1;
  }
  for (int a = 0; a < 3; a++) {
    info->dims[a] = (int64_t)v->shape[2 - a];
    info->spacing[a] = spacing[a];
  }
  rf_status st = rf_volume_info_check(info);
  if (st != RF_OK) {
    char line[200];
    snprintf(line, sizeof line, "volume %lld x %lld x %lld, spacing %g, %g, %g: %s",
             (long long)info->dims[0], (long long)info->dims[1], (long long)info->dims[2],
             spacing[0], spacing[1], spacing[2], rf_strerror(st));
    PyBuffer_Release(v);
    raise_status(st, line);
    return -1;
  }
  return 0;
}

/* get_volume_buffer with the spacing (sx, sy, sz) or None (1, 1, 1). */
static int get_spaced_buffer(PyObject *o, PyObject *spacing, Py_buffer *v, rf_volume_info *info) {
  double sp[3] = {1, 1, 1};
  int have_sp;
  if (triple_d(spacing, sp, &have_sp) != 0) return -1;
  return get_volume_buffer(o, v, info, sp);
}

/* Copy planes [z0, z0 + nz) of a strided buffer into dst, x fastest. */
static void copy_planes(const Py_buffer *v, int64_t z0, int64_t nz, char *dst) {
  const size_t item = (size_t)v->itemsize;
  const Py_ssize_t ny = v->shape[1], nx = v->shape[2];
  const size_t row = (size_t)nx * item;
  for (int64_t z = z0; z < z0 + nz; z++)
    for (Py_ssize_t y = 0; y < ny; y++, dst += row) {
      const char *src = (const char *)v->buf + z * v->strides[0] + y * v->strides[1];
      if (v->strides[2] == (Py_ssize_t)item) {
        memcpy(dst, src, row);
      } else {
        for (Py_ssize_t x = 0; x < nx; x++) memcpy(dst + (size_t)x * item, src + x * v->strides[2], item);
      }
    }
}

/* ---- the progress and wait loop of a render ------------------------------ */

typedef struct render_job {
  rf_renderer *r;
  rf_render_settings s;
  rf_image *img;
  rf_worker_stats *stats;
  char err[ERRLEN];
  rf_status st;
  /* progress: per worker, from the engine's hook */
  int workers;
  _Atomic uint64_t *done, *total;
  /* completion */
  pthread_mutex_t m;
  pthread_cond_t c;
  int finished;
} render_job;

static void on_progress(void *user, int worker, uint64_t done, uint64_t total) {
  render_job *j = user;
  if (worker < 0 || worker >= j->workers) return;
  atomic_store_explicit(&j->total[worker], total, memory_order_relaxed);
  atomic_store_explicit(&j->done[worker], done, memory_order_relaxed);
}

static void progress_sum(render_job *j, uint64_t *done, uint64_t *total) {
  *done = *total = 0;
  for (int w = 0; w < j->workers; w++) {
    *done += atomic_load_explicit(&j->done[w], memory_order_relaxed);
    *total += atomic_load_explicit(&j->total[w], memory_order_relaxed);
  }
}

static void *job_main(void *arg) {
  render_job *j = arg;
  j->st = rf_renderer_render(j->r, &j->s, j->img, j->stats, j->err, sizeof j->err);
  pthread_mutex_lock(&j->m);
  j->finished = 1;
  pthread_cond_signal(&j->c);
  pthread_mutex_unlock(&j->m);
  return NULL;
}

/* Wait for the job up to POLL_MS; 1 when it has finished. */
static int job_wait(render_job *j) {
  struct timespec ts;
  clock_gettime(CLOCK_REALTIME, &ts);
  ts.tv_nsec += POLL_MS * 1000000L;
  if (ts.tv_nsec >= 1000000000L) ts.tv_sec++, ts.tv_nsec -= 1000000000L;
  pthread_mutex_lock(&j->m);
  while (!j->finished)
    if (pthread_cond_timedwait(&j->c, &j->m, &ts) == ETIMEDOUT) break;
  int f = j->finished;
  pthread_mutex_unlock(&j->m);
  return f;
}

static int call_progress(PyObject *cb, uint64_t done, uint64_t total) {
  PyObject *res = PyObject_CallFunction(cb, "KK", (unsigned long long)done,
                                        (unsigned long long)total);
  if (!res) return -1;
  Py_DECREF(res);
  return 0;
}

/* Run the job on a helper thread. Called with the GIL released (*ts is the
 * saved thread state); returns with it released. 0, or -1 with a Python
 * exception set (KeyboardInterrupt, or the progress callback's): the render
 * was then cancelled and has stopped. */
static int run_job(render_job *j, PyObject *progress, PyThreadState **ts) {
  pthread_t th;
  int failed = 0;
  uint64_t last_done = UINT64_MAX, d, t;
  if (pthread_create(&th, NULL, job_main, j) != 0) {
    j->st = RF_ETHREAD;
    snprintf(j->err, sizeof j->err, "cannot start the render thread");
    return 0;
  }
  while (!job_wait(j)) {
    if (failed) continue;
    PyEval_RestoreThread(*ts);
    if (PyErr_CheckSignals() != 0) {
      failed = 1;
    } else if (progress) {
      progress_sum(j, &d, &t);
      if (d != last_done && t > 0) {
        last_done = d;
        if (call_progress(progress, d, t) != 0) failed = 1;
      }
    }
    *ts = PyEval_SaveThread();
    if (failed) rf_renderer_cancel(j->r);
  }
  pthread_join(th, NULL);
  /* Ctrl-C too late to stop a render that finished: the cancel it made must
   * not stop the next one (rf_renderer_cancel is sticky). */
  if (failed && j->st != RF_EABORT) rf_renderer_cancel_clear(j->r);
  if (failed) return -1;
  if (progress && j->st == RF_OK) {
    progress_sum(j, &d, &t);
    PyEval_RestoreThread(*ts);
    failed = call_progress(progress, t, t) != 0;
    *ts = PyEval_SaveThread();
  }
  return failed ? -1 : 0;
}

/* ---- the Renderer type -------------------------------------------------- */

typedef struct {
  PyObject_HEAD
  rf_renderer *r;
  int workers, level;
  uint64_t seed;
  double lo, hi;       /* the volume's value range */
  rf_grid grid;
  pthread_mutex_t lock; /* one render at a time; guards the caches below */
  int lock_ok;
  int busy;             /* a render holds the lock (read under the GIL) */
  unsigned long owner;  /* ... from this Python thread */
  /* the last transfer function, prepared */
  rf_tf *tf;
  char *tf_spec;
  int tf_have_range;
  double tf_range[2], tf_step;
  /* the last one-frame float image, reused when the size matches */
  rf_image *img;
  rf_worker_stats *stats;
} RendererObject;

static void renderer_free_caches(RendererObject *self) {
  rf_tf_close(&self->tf);
  free(self->tf_spec);
  self->tf_spec = NULL;
  rf_image_close(&self->img);
}

static void renderer_dealloc(PyObject *o) {
  RendererObject *self = (RendererObject *)o;
  PyTypeObject *tp = Py_TYPE(o);
  rf_renderer_close(&self->r);
  renderer_free_caches(self);
  free(self->stats);
  if (self->lock_ok) pthread_mutex_destroy(&self->lock);
  freefunc tp_free = (freefunc)PyType_GetSlot(tp, Py_tp_free);
  tp_free(o);
  Py_DECREF(tp);
}

/* _Renderer(source, provider, cell, cell_given, workers, seed, io_threads,
 *           dims, dtype, spacing, level): source is a path or a 3-D buffer;
 *           level the resolution level of a store or OME-Zarr path. */
static PyObject *renderer_new(PyTypeObject *tp, PyObject *args, PyObject *kw) {
  static char *kwlist[] = {"source", "provider", "cell", "cell_given", "workers", "seed",
                           "io_threads", "dims", "dtype", "spacing", "level", NULL};
  PyObject *source, *dims = Py_None, *dtype = Py_None, *spacing = Py_None;
  const char *provider = "shm";
  int cell = 16, cell_given = 0, workers = 0, io_threads = 0, level = 0;
  unsigned long long seed = 1;
  if (!PyArg_ParseTupleAndKeywords(args, kw, "O|sipiKiOOOi", kwlist, &source, &provider, &cell,
                                   &cell_given, &workers, &seed, &io_threads, &dims, &dtype,
                                   &spacing, &level))
    return NULL;
  rf_renderer_settings rs;
  rf_renderer_settings_default(&rs);
  rs.provider = provider;
  rs.cell = cell;
  rs.cell_given = cell_given;
  rs.workers = workers > 0 ? workers : online_cores();
  rs.seed = (uint64_t)seed;
  rs.io_threads = io_threads;

  PyObject *path = NULL;
  rf_volume *vol = NULL;
  Py_buffer view;
  int have_view = 0;
  if (is_buffer(source)) {
    rf_volume_info info;
    if (get_spaced_buffer(source, spacing, &view, &info) != 0) return NULL;
    have_view = 1;
    rf_status st = rf_volume_create(&vol, &info);
    if (st != RF_OK) {
      PyBuffer_Release(&view);
      return raise_status(st, "cannot allocate the volume");
    }
    int contiguous = PyBuffer_IsContiguous(&view, 'C');
    Py_BEGIN_ALLOW_THREADS
    if (contiguous)
      memcpy(rf_volume_data(vol), view.buf, (size_t)view.len);
    else
      copy_planes(&view, 0, info.dims[2], rf_volume_data(vol));
    Py_END_ALLOW_THREADS
    rs.resident = vol;
  } else {
    if (make_hints(dims, dtype, spacing, &rs.hints) != 0) return NULL;
    if (!(path = fs_path(source))) return NULL;
    rs.volume = PyBytes_AsString(path);
    rs.hints.level = level;
  }
  if (have_view) PyBuffer_Release(&view); /* the volume holds its own copy */

  RendererObject *self = (RendererObject *)PyType_GenericAlloc(tp, 0);
  if (!self) {
    Py_XDECREF(path);
    rf_volume_close(&vol);
    return NULL;
  }
  char err[ERRLEN] = "";
  rf_status st;
  rf_renderer *r = NULL;
  Py_BEGIN_ALLOW_THREADS
  st = rf_renderer_open(&r, &rs, err, sizeof err);
  Py_END_ALLOW_THREADS
  rf_volume_close(&vol); /* the renderer's cells are its own */
  Py_XDECREF(path);
  if (st != RF_OK) {
    Py_DECREF(self);
    return raise_status(st, err);
  }
  self->r = r;
  self->level = rs.hints.level;
  self->workers = rs.workers;
  self->seed = rs.seed;
  self->grid = *rf_renderer_grid(r);
  rf_renderer_value_range(r, &self->lo, &self->hi);
  self->stats = calloc((size_t)rs.workers, sizeof *self->stats);
  self->lock_ok = pthread_mutex_init(&self->lock, NULL) == 0;
  if (!self->stats || !self->lock_ok) {
    Py_DECREF(self);
    return PyErr_NoMemory();
  }
  return (PyObject *)self;
}

static int renderer_check_open(RendererObject *self) {
  if (self->r) return 0;
  raise_einval("the renderer is closed");
  return -1;
}

/* The transfer function for (spec, range, step), as rf-render makes it:
 * the given range, else the spec's own, else the data's min and max (hi
 * raised to lo + 1 for a constant volume); then prepared for step. Reuses
 * the last one when nothing changed. Called with the lock held, GIL
 * released. */
static rf_status renderer_tf(RendererObject *self, const char *spec, int have_range,
                             const double range[2], double step, char *err, size_t el) {
  if (self->tf && strcmp(self->tf_spec, spec) == 0 && self->tf_have_range == have_range &&
      (!have_range || (self->tf_range[0] == range[0] && self->tf_range[1] == range[1])) &&
      self->tf_step == step)
    return RF_OK;
  rf_tf_close(&self->tf);
  free(self->tf_spec);
  self->tf_spec = NULL;
  rf_tf *tf = NULL;
  char e[ERRLEN - 64];
  rf_status st = rf_tf_parse(spec, &tf, e, sizeof e);
  if (st != RF_OK) {
    snprintf(err, el, "tf: %s", e);
    return st;
  }
  double lo = have_range ? range[0] : self->lo;
  double hi = have_range ? range[1] : self->hi > self->lo ? self->hi : self->lo + 1;
  if (have_range || !rf_tf_range_is_set(tf)) {
    st = rf_tf_set_range(tf, lo, hi);
    if (st != RF_OK) {
      snprintf(err, el, "%s: value range [%g, %g] does not fit the transfer function",
               have_range ? "range" : "the volume", lo, hi);
      rf_tf_close(&tf);
      return st;
    }
  }
  st = rf_tf_prepare(tf, step);
  if (st != RF_OK) {
    snprintf(err, el, "step: %g is not a valid sample step", step);
    rf_tf_close(&tf);
    return st;
  }
  if (!(self->tf_spec = strdup(spec))) {
    rf_tf_close(&tf);
    snprintf(err, el, "out of memory");
    return RF_ENOMEM;
  }
  self->tf = tf;
  self->tf_have_range = have_range;
  self->tf_range[0] = have_range ? range[0] : 0;
  self->tf_range[1] = have_range ? range[1] : 0;
  self->tf_step = step;
  return RF_OK;
}

/* A zeroed float image of the size (the engine writes only the pixels whose
 * rays meet the volume). */
static rf_status renderer_image(RendererObject *self, int w, int h, int frames) {
  rf_image *img = self->img;
  if (img && rf_image_width(img) == w && rf_image_height(img) == h &&
      rf_image_frames(img) == frames) {
    for (int f = 0; f < frames; f++)
      memset(rf_image_frame(img, f), 0, (size_t)w * (size_t)h * 4 * sizeof(float));
    return RF_OK;
  }
  rf_image_close(&self->img);
  return rf_image_create(&self->img, w, h, frames);
}

static PyObject *stats_list(const rf_worker_stats *pw, int workers) {
  PyObject *list = PyList_New(workers);
  if (!list) return NULL;
  for (int w = 0; w < workers; w++) {
    const rf_worker_stats *s = &pw[w];
    PyObject *d = Py_BuildValue(
        "{s:i,s:K,s:K,s:K,s:K,s:K,s:K,s:K,s:K,s:K,s:K,s:K,s:K,s:K,s:K,s:K,s:d,s:d,s:d,s:K}",
        "worker", w,
        "phases", (unsigned long long)s->phases, "rays", (unsigned long long)s->rays, "samples",
        (unsigned long long)s->samples, "cells_needed", (unsigned long long)s->cells_needed,
        "fetches", (unsigned long long)s->fetches, "refetches", (unsigned long long)s->refetches,
        "wasted_fetches", (unsigned long long)s->wasted_fetches, "cache_hits",
        (unsigned long long)s->cache_hits, "decompressions",
        (unsigned long long)s->decompressions, "bytes_read", (unsigned long long)s->bytes_read,
        "read_calls", (unsigned long long)s->read_calls, "messages",
        (unsigned long long)s->messages, "bytes_sent", (unsigned long long)s->bytes_sent,
        "skipped_cells", (unsigned long long)s->skipped_cells, "block_masks",
        (unsigned long long)s->block_masks, "render_s", s->render_s,
        "stall_s", s->stall_s, "first_phase_s", s->first_phase_s, "peak_cache_bytes",
        (unsigned long long)s->peak_cache_bytes);
    if (d && s->light_rays) { /* the light sweep's own counters, as rf-render's "light" */
      PyObject *l = Py_BuildValue(
          "{s:K,s:K,s:K,s:K,s:K,s:d}", "rays", (unsigned long long)s->light_rays, "samples",
          (unsigned long long)s->light_samples, "cells_needed",
          (unsigned long long)s->light_cells_needed, "fetches",
          (unsigned long long)s->light_fetches, "refetches",
          (unsigned long long)s->light_refetches, "light_s", s->light_s);
      if (!l || PyDict_SetItemString(d, "light", l) != 0) Py_CLEAR(d);
      Py_XDECREF(l);
    }
    if (!d) {
      Py_DECREF(list);
      return NULL;
    }
    PyList_SetItem(list, w, d); /* steals d */
  }
  return list;
}

/* render(width, height, frames, projection, azimuth, elevation, zoom, fov,
 *        rotate, step, tf, range, shading, skip, opacity_threshold,
 *        traversal, cache, stripe, frames_per_phase, progress, stats,
 *        light, shadows, shadow_res, shadow_level, fetch_ahead)
 * -> (bytearray of frames*height*width*4 RGBA8, per-worker stats or None) */
static PyObject *renderer_render(PyObject *o, PyObject *args, PyObject *kw) {
  static char *kwlist[] = {"width", "height", "frames", "projection", "azimuth", "elevation",
                           "zoom", "fov", "rotate", "step", "tf", "range", "shading", "skip",
                           "opacity_threshold", "traversal", "cache", "stripe",
                           "frames_per_phase", "progress", "stats", "light", "shadows",
                           "shadow_res", "shadow_level", "fetch_ahead", NULL};
  RendererObject *self = (RendererObject *)o;
  int width, height, frames, shading = 0, skip = 1, cache = 64, stripe = 0, fpp = 0,
                                 want_stats = 0, shadows = 0, shadow_res = 0, shadow_level = 0;
  const char *projection = "parallel", *spec = "ramp:0.1,0.9,1", *traversal = "rayfront",
             *fetch_ahead = "auto";
  double az = 30, el = 20, zoom = 1, fov = 30, rotate = 1, step = 0.5, threshold = 0.99;
  PyObject *range = Py_None, *progress = Py_None, *light = Py_None;
  if (!PyArg_ParseTupleAndKeywords(args, kw, "iii|sddddddsOppdsiiiOpOpiis", kwlist, &width,
                                   &height, &frames, &projection, &az, &el, &zoom, &fov, &rotate,
                                   &step, &spec, &range, &shading, &skip, &threshold, &traversal,
                                   &cache, &stripe, &fpp, &progress, &want_stats, &light,
                                   &shadows, &shadow_res, &shadow_level, &fetch_ahead))
    return NULL;
  if (renderer_check_open(self) != 0) return NULL;
  if (progress != Py_None && !PyCallable_Check(progress)) {
    PyErr_SetString(PyExc_TypeError, "progress must be callable or None");
    return NULL;
  }
  if (self->busy && self->owner == PyThread_get_thread_ident())
    return raise_einval("render called from its own progress callback");

  rf_render_settings s;
  rf_render_settings_default(&s);
  s.width = width;
  s.height = height;
  s.frames = frames;
  if (strcmp(projection, "parallel") == 0) s.camera.projection = RF_PROJECTION_PARALLEL;
  else if (strcmp(projection, "perspective") == 0) s.camera.projection = RF_PROJECTION_PERSPECTIVE;
  else return raise_einval("projection is not one of parallel, perspective");
  s.camera.azimuth = az;
  s.camera.elevation = el;
  s.camera.zoom = zoom;
  s.camera.fov = fov;
  s.rotate = rotate;
  s.step = step;
  s.shading = shading;
  s.skip_empty = skip;
  s.opacity_threshold = (float)threshold;
  if (rf_traversal_parse(traversal, &s.traversal) != RF_OK)
    return raise_einval("traversal is not one of rayfront, scanline, spiral, hilbert");
  if (strcmp(fetch_ahead, "auto") == 0) s.fetch_ahead = RF_FETCH_AHEAD_AUTO;
  else if (strcmp(fetch_ahead, "always") == 0) s.fetch_ahead = RF_FETCH_AHEAD_ALWAYS;
  else if (strcmp(fetch_ahead, "never") == 0) s.fetch_ahead = RF_FETCH_AHEAD_NEVER;
  else return raise_einval("fetch_ahead is not one of auto, always, never");
  s.cache_cells = cache;
  s.stripe = stripe;
  s.frames_per_phase = fpp;
  s.workers = self->workers;
  s.seed = self->seed;
  /* None: the headlight (or, with shadows, the default light direction) */
  if (light != Py_None && !PyArg_ParseTuple(light, "dd", &s.light_azimuth, &s.light_elevation))
    return NULL;
  s.light = light != Py_None || shadows;
  s.shadows = shadows;
  s.shadow_res = shadow_res;
  s.shadow_level = shadow_level;
  double rng[2] = {0, 0};
  int have_range = range != Py_None;
  if (have_range && !PyArg_ParseTuple(range, "dd", &rng[0], &rng[1])) return NULL;
  if (width < 1 || height < 1 || frames < 1 || width > 16384 || height > 16384)
    return raise_status(RF_ERANGE, "image size or frames out of range");
  size_t px = (size_t)width * (size_t)height, n = px * 4;
  if ((size_t)frames > (size_t)PY_SSIZE_T_MAX / n)
    return raise_status(RF_EOVERFLOW, "the image does not fit in memory");
  n *= (size_t)frames;

  PyObject *out = PyByteArray_FromStringAndSize(NULL, (Py_ssize_t)n);
  if (!out) return NULL;
  uint8_t *dst = (uint8_t *)PyByteArray_AsString(out);
  render_job *j = calloc(1, sizeof *j);
  _Atomic uint64_t *counts = calloc((size_t)self->workers * 2, sizeof *counts);
  if (!j || !counts) {
    free(j);
    free(counts);
    Py_DECREF(out);
    return PyErr_NoMemory();
  }
  j->workers = self->workers;
  j->done = counts;
  j->total = counts + self->workers;
  pthread_mutex_init(&j->m, NULL);
  pthread_cond_init(&j->c, NULL);
  j->r = self->r;
  j->s = s;
  j->s.on_progress = on_progress;
  j->s.user = j;
  j->st = RF_OK;

  int interrupted = 0;
  unsigned long me = PyThread_get_thread_ident();
  PyThreadState *ts = PyEval_SaveThread();
  pthread_mutex_lock(&self->lock);
  PyEval_RestoreThread(ts); /* flags read under the GIL */
  self->busy = 1;
  self->owner = me;
  ts = PyEval_SaveThread();
  j->st = renderer_tf(self, spec, have_range, rng, step, j->err, sizeof j->err);
  if (j->st == RF_OK) {
    j->s.tf = self->tf;
    j->st = renderer_image(self, width, height, frames);
    if (j->st != RF_OK) snprintf(j->err, sizeof j->err, "image %dx%d x %d frames: %s", width,
                                 height, frames, rf_strerror(j->st));
  }
  if (j->st == RF_OK) {
    j->img = self->img;
    j->stats = self->stats;
    interrupted = run_job(j, progress == Py_None ? NULL : progress, &ts) != 0;
  }
  if (!interrupted && j->st == RF_OK)
    for (int f = 0; f < frames; f++)
      (void)rf_rgba_to_rgba8(rf_image_cframe(self->img, f), px, dst + (size_t)f * px * 4);
  /* Keep a one-frame image for the next turned view; an animation's frames
   * are freed now rather than held for the renderer's life. */
  if (frames > 1) rf_image_close(&self->img);
  PyEval_RestoreThread(ts);
  self->busy = 0;
  pthread_mutex_unlock(&self->lock);

  PyObject *result = NULL;
  if (interrupted) {
    /* the exception is set */
  } else if (j->st != RF_OK) {
    raise_status(j->st, j->err);
  } else {
    PyObject *st = want_stats ? stats_list(self->stats, self->workers) : Py_NewRef(Py_None);
    if (st) result = Py_BuildValue("(NN)", Py_NewRef(out), st);
  }
  pthread_mutex_destroy(&j->m);
  pthread_cond_destroy(&j->c);
  free(j);
  free(counts);
  Py_DECREF(out);
  return result;
}

static PyObject *renderer_cancel(PyObject *o, PyObject *unused) {
  RendererObject *self = (RendererObject *)o;
  (void)unused;
  if (self->r) rf_renderer_cancel(self->r);
  Py_RETURN_NONE;
}

static PyObject *renderer_close(PyObject *o, PyObject *unused) {
  RendererObject *self = (RendererObject *)o;
  (void)unused;
  if (!self->r) Py_RETURN_NONE;
  if (self->busy && self->owner == PyThread_get_thread_ident())
    return raise_einval("close called from a progress callback of the same renderer");
  Py_BEGIN_ALLOW_THREADS
  pthread_mutex_lock(&self->lock); /* waits for a render in progress */
  rf_renderer_close(&self->r);
  renderer_free_caches(self);
  pthread_mutex_unlock(&self->lock);
  Py_END_ALLOW_THREADS
  Py_RETURN_NONE;
}

static PyObject *renderer_info(PyObject *o, PyObject *unused) {
  RendererObject *self = (RendererObject *)o;
  (void)unused;
  if (renderer_check_open(self) != 0) return NULL;
  const rf_grid *g = &self->grid;
  return Py_BuildValue("{s:s,s:i,s:K,s:i,s:(LLL),s:(ddd),s:i,s:(iii),s:L,s:(dd)}", "provider",
                       rf_renderer_provider(self->r), "workers", self->workers, "seed",
                       (unsigned long long)self->seed, "level", self->level, "dims",
                       (long long)g->dims[0],
                       (long long)g->dims[1], (long long)g->dims[2], "spacing", g->spacing[0],
                       g->spacing[1], g->spacing[2], "cell", g->cell, "ncells", g->ncells[0],
                       g->ncells[1], g->ncells[2], "cells_total", (long long)g->cells_total,
                       "value_range", self->lo, self->hi);
}

static PyMethodDef renderer_methods[] = {
    {"render", (PyCFunction)(void (*)(void))renderer_render, METH_VARARGS | METH_KEYWORDS,
     "render(width, height, frames, ...) -> (bytearray, stats or None)"},
    {"cancel", renderer_cancel, METH_NOARGS, "Stop the render in progress (any thread)."},
    {"close", renderer_close, METH_NOARGS, "Close the providers and free the cells."},
    {"info", renderer_info, METH_NOARGS, "The volume's grid and the renderer's settings."},
    {NULL, NULL, 0, NULL}};

static PyType_Slot renderer_slots[] = {
    {Py_tp_new, (void *)renderer_new},
    {Py_tp_dealloc, (void *)renderer_dealloc},
    {Py_tp_methods, renderer_methods},
    {Py_tp_doc, "The C renderer under rayfront.Renderer: a volume opened once."},
    {0, NULL}};

static PyType_Spec renderer_spec = {"rayfront._rayfront._Renderer", sizeof(RendererObject), 0,
                                    Py_TPFLAGS_DEFAULT, renderer_slots};

/* ---- module functions ----------------------------------------------------- */

static PyObject *presets(PyObject *self, PyObject *unused) {
  (void)self, (void)unused;
  size_t n = rf_tf_preset_count();
  PyObject *list = PyList_New((Py_ssize_t)n);
  if (!list) return NULL;
  for (size_t i = 0; i < n; i++) {
    PyObject *t = Py_BuildValue("(ss)", rf_tf_preset_name(i), rf_tf_preset_description(i));
    if (!t) {
      Py_DECREF(list);
      return NULL;
    }
    PyList_SetItem(list, (Py_ssize_t)i, t);
  }
  return list;
}

static PyObject *check_tf(PyObject *self, PyObject *args) {
  const char *spec;
  (void)self;
  if (!PyArg_ParseTuple(args, "s", &spec)) return NULL;
  rf_tf *tf = NULL;
  char e[ERRLEN - 64], line[ERRLEN];
  rf_status st;
  Py_BEGIN_ALLOW_THREADS
  st = rf_tf_parse(spec, &tf, e, sizeof e);
  Py_END_ALLOW_THREADS
  if (st != RF_OK) {
    snprintf(line, sizeof line, "tf: %s", e);
    return raise_status(st, line);
  }
  rf_tf_close(&tf);
  Py_RETURN_NONE;
}

static PyObject *status_name(PyObject *self, PyObject *args) {
  int code;
  (void)self;
  if (!PyArg_ParseTuple(args, "i", &code)) return NULL;
  return Py_BuildValue("(ss)", rf_status_name((rf_status)code), rf_strerror((rf_status)code));
}

/* dataset(name, x, y, z) -> bytearray of z*y*x uint8 */
static PyObject *dataset(PyObject *self, PyObject *args) {
  const char *name;
  long long d[3];
  (void)self;
  if (!PyArg_ParseTuple(args, "sLLL", &name, &d[0], &d[1], &d[2])) return NULL;
  rf_dataset ds;
  if (rf_dataset_parse(name, &ds) != RF_OK) {
    char line[200];
    snprintf(line, sizeof line, "dataset '%.100s' is not one of transparent, head, spheres",
             name);
    return raise_einval(line);
  }
  rf_volume_info info = {{d[0], d[1], d[2]}, {1, 1, 1}, RF_DTYPE_UINT8};
  rf_status st = rf_volume_info_check(&info);
  if (st != RF_OK) return raise_status(st, "dataset size out of range");
  PyObject *out = PyByteArray_FromStringAndSize(NULL, (Py_ssize_t)(d[0] * d[1] * d[2]));
  if (!out) return NULL;
  uint8_t *dst = (uint8_t *)PyByteArray_AsString(out);
  int64_t dims[3] = {d[0], d[1], d[2]};
  Py_BEGIN_ALLOW_THREADS
  st = rf_dataset_slab(ds, dims, 0, dims[2], dst);
  Py_END_ALLOW_THREADS
  if (st != RF_OK) {
    Py_DECREF(out);
    return raise_status(st, "generating the dataset failed");
  }
  return out;
}

/* read_volume(path, dims, dtype, spacing) -> (bytearray, (x, y, z), dtype, spacing) */
static PyObject *read_volume(PyObject *self, PyObject *args) {
  PyObject *src, *dims, *dtype, *spacing;
  (void)self;
  if (!PyArg_ParseTuple(args, "OOOO", &src, &dims, &dtype, &spacing)) return NULL;
  rf_read_hints h;
  if (make_hints(dims, dtype, spacing, &h) != 0) return NULL;
  PyObject *path = fs_path(src);
  if (!path) return NULL;
  rf_volume_slabs *in = NULL;
  char err[ERRLEN] = "";
  rf_status st;
  Py_BEGIN_ALLOW_THREADS
  st = rf_volume_slabs_open(PyBytes_AsString(path), &h, &in, err, sizeof err);
  Py_END_ALLOW_THREADS
  Py_DECREF(path);
  if (st != RF_OK) return raise_status(st, err);
  const rf_volume_info info = *rf_volume_slabs_info(in);
  size_t bytes = (size_t)info.dims[0] * (size_t)info.dims[1] * (size_t)info.dims[2] *
                 rf_dtype_size(info.dtype);
  PyObject *out = bytes <= (size_t)PY_SSIZE_T_MAX
                      ? PyByteArray_FromStringAndSize(NULL, (Py_ssize_t)bytes)
                      : PyErr_NoMemory();
  if (!out) {
    rf_volume_slabs_close(&in);
    return NULL;
  }
  char *dst = PyByteArray_AsString(out);
  Py_BEGIN_ALLOW_THREADS
  st = rf_volume_slabs_read(in, info.dims[2], dst, err, sizeof err);
  rf_volume_slabs_close(&in);
  Py_END_ALLOW_THREADS
  if (st != RF_OK) {
    Py_DECREF(out);
    return raise_status(st, err);
  }
  return Py_BuildValue("(N(LLL)s(ddd))", out, (long long)info.dims[0], (long long)info.dims[1],
                       (long long)info.dims[2], rf_dtype_name(info.dtype), info.spacing[0],
                       info.spacing[1], info.spacing[2]);
}

/* Opens the store named by the arguments, (path[, level]); 0, or -1 with
 * the error raised. */
static int open_store(PyObject *args, rf_store **d) {
  PyObject *src;
  int level = 0;
  if (!PyArg_ParseTuple(args, "O|i", &src, &level)) return -1;
  PyObject *path = fs_path(src);
  if (!path) return -1;
  char err[ERRLEN] = "";
  rf_status st;
  Py_BEGIN_ALLOW_THREADS
  st = rf_store_open_level(d, PyBytes_AsString(path), level, NULL, err, sizeof err);
  Py_END_ALLOW_THREADS
  Py_DECREF(path);
  if (st != RF_OK) {
    raise_status(st, err);
    return -1;
  }
  return 0;
}

/* [{dims, spacing, ncells, cells, compressed_bytes, raw_bytes}] per level. */
static PyObject *store_levels_list(const rf_store *d, int n) {
  PyObject *list = PyList_New(n);
  for (int l = 0; list && l < n; l++) {
    rf_store_level_info li;
    rf_store_get_level_info(d, l, &li);
    PyObject *e = Py_BuildValue("{s:i,s:(LLL),s:(ddd),s:(iii),s:L,s:K,s:K}", "level", l, "dims",
                                (long long)li.dims[0], (long long)li.dims[1],
                                (long long)li.dims[2], "spacing", li.spacing[0], li.spacing[1],
                                li.spacing[2], "ncells", li.ncells[0], li.ncells[1], li.ncells[2],
                                "cells", (long long)li.cells, "compressed_bytes",
                                (unsigned long long)li.compressed_bytes, "raw_bytes",
                                (unsigned long long)li.raw_bytes);
    if (!e) Py_CLEAR(list);
    else PyList_SetItem(list, l, e);
  }
  return list;
}

/* input_levels(path, dims, dtype, spacing) -> [((x, y, z), (sx, sy, sz))]
 * for a store or an OME-Zarr multiscale, or None for an input of one level
 * (not opened). */
static PyObject *input_levels(PyObject *self, PyObject *args) {
  PyObject *src, *dims, *dtype, *spacing;
  (void)self;
  if (!PyArg_ParseTuple(args, "OOOO", &src, &dims, &dtype, &spacing)) return NULL;
  rf_read_hints h;
  if (make_hints(dims, dtype, spacing, &h) != 0) return NULL;
  PyObject *path = fs_path(src);
  if (!path) return NULL;
  const char *p = PyBytes_AsString(path);
  if (!rf_input_may_have_levels(p)) {
    Py_DECREF(path);
    Py_RETURN_NONE;
  }
  rf_volume_info lv[RF_STORE_MAX_LEVELS];
  char err[ERRLEN] = "";
  int n;
  Py_BEGIN_ALLOW_THREADS
  n = rf_input_levels(p, &h, lv, RF_STORE_MAX_LEVELS, err, sizeof err);
  Py_END_ALLOW_THREADS
  Py_DECREF(path);
  if (n < 0) return raise_status(RF_EFORMAT, err);
  PyObject *list = PyList_New(n);
  for (int l = 0; list && l < n; l++) {
    PyObject *e = Py_BuildValue("((LLL)(ddd))", (long long)lv[l].dims[0], (long long)lv[l].dims[1],
                                (long long)lv[l].dims[2], lv[l].spacing[0], lv[l].spacing[1],
                                lv[l].spacing[2]);
    if (!e) Py_CLEAR(list);
    else PyList_SetItem(list, l, e);
  }
  return list;
}

/* shadow_level_for((x, y, z)) -> the light level the size asks for */
static PyObject *shadow_level_for(PyObject *self, PyObject *args) {
  long long d[3];
  (void)self;
  if (!PyArg_ParseTuple(args, "(LLL)", &d[0], &d[1], &d[2])) return NULL;
  const int64_t dims[3] = {d[0], d[1], d[2]};
  return PyLong_FromLong(rf_shadow_level_for(dims));
}

/* level_pick(projection, zoom, fov, width, height, extent, [spacing]) -> level */
static PyObject *level_pick(PyObject *self, PyObject *args) {
  const char *projection;
  double zoom, fov, ext[3];
  int w, h;
  PyObject *sps;
  (void)self;
  if (!PyArg_ParseTuple(args, "sddii(ddd)O", &projection, &zoom, &fov, &w, &h, &ext[0], &ext[1],
                        &ext[2], &sps))
    return NULL;
  rf_camera cam;
  rf_camera_default(&cam);
  cam.projection = strcmp(projection, "perspective") == 0 ? RF_PROJECTION_PERSPECTIVE
                                                         : RF_PROJECTION_PARALLEL;
  cam.zoom = zoom;
  cam.fov = fov;
  double sp[RF_STORE_MAX_LEVELS][3];
  Py_ssize_t n = PySequence_Size(sps);
  if (n < 1 || n > RF_STORE_MAX_LEVELS) return raise_einval("level_pick: 1..32 spacings");
  for (Py_ssize_t l = 0; l < n; l++) {
    PyObject *t = PySequence_GetItem(sps, l);
    int ok = t && PyArg_ParseTuple(t, "ddd", &sp[l][0], &sp[l][1], &sp[l][2]);
    Py_XDECREF(t);
    if (!ok) return NULL;
  }
  return PyLong_FromLong(rf_level_pick(&cam, ext, w, h, (const double(*)[3])sp, (int)n));
}

static PyObject *store_info(PyObject *self, PyObject *args) {
  (void)self;
  rf_store *d = NULL;
  if (open_store(args, &d) != 0) return NULL;
  rf_store_info in;
  rf_store_get_info(d, &in);
  PyObject *levels = store_levels_list(d, in.levels);
  rf_store_close(&d);
  if (!levels) return NULL;
  const rf_volume_info *v = &in.volume;
  return Py_BuildValue(
      "{s:i,s:(LLL),s:(ddd),s:s,s:i,s:i,s:i,s:L,s:(iii),s:K,s:K,s:K,s:K,s:L,s:L,s:(dd),s:N}",
      "version", in.version, "dims", (long long)v->dims[0], (long long)v->dims[1],
      (long long)v->dims[2], "spacing", v->spacing[0], v->spacing[1], v->spacing[2], "dtype",
      rf_dtype_name(v->dtype), "cell", in.cell, "ghost", in.ghost, "zstd_level", in.zstd_level,
      "cells_total", (long long)in.cells_total, "ncells", in.ncells[0], in.ncells[1],
      in.ncells[2], "file_bytes", (unsigned long long)in.file_bytes, "compressed_bytes",
      (unsigned long long)in.compressed_bytes, "raw_bytes", (unsigned long long)in.raw_bytes,
      "max_frame_bytes", (unsigned long long)in.max_frame_bytes, "constant_cells",
      (long long)in.constant_cells, "zero_cells", (long long)in.zero_cells, "value_range",
      in.value_lo, in.value_hi, "levels", levels);
}

/* The bad cells verify finds, kept for the caller (at most VERIFY_KEEP). */
#define VERIFY_KEEP 1000
typedef struct bad_cell {
  int64_t cell;
  rf_status st;
  char line[256];
} bad_cell;
typedef struct verify_acc {
  bad_cell *cells;
  int n;
} verify_acc;

static void on_bad(void *user, int64_t cell, rf_status st, const char *line) {
  verify_acc *a = user;
  if (a->n >= VERIFY_KEEP) return;
  bad_cell *b = &a->cells[a->n++];
  b->cell = cell;
  b->st = st;
  snprintf(b->line, sizeof b->line, "%s", line ? line : "");
}

/* store_verify(path, level, filter) -> (status, cells_total, bad, [(cell,
 * status_name, line)], first_line): one level's frames and ghosts, and with
 * filter (the level above is sound) that its voxels are its mean. */
static PyObject *store_verify(PyObject *self, PyObject *args) {
  (void)self;
  rf_store *d = NULL;
  PyObject *src;
  int level = 0, filter = 0;
  if (!PyArg_ParseTuple(args, "O|ip", &src, &level, &filter)) return NULL;
  PyObject *sub = Py_BuildValue("(Oi)", src, level);
  if (!sub) return NULL;
  int bad_open = open_store(sub, &d) != 0;
  Py_DECREF(sub);
  if (bad_open) return NULL;
  verify_acc acc = {calloc(VERIFY_KEEP, sizeof(bad_cell)), 0};
  if (!acc.cells) {
    rf_store_close(&d);
    return PyErr_NoMemory();
  }
  int64_t bad = 0, total = rf_store_grid(d)->cells_total;
  char err[ERRLEN] = "";
  rf_status st;
  rf_store_info in;
  rf_store_get_info(d, &in);
  Py_BEGIN_ALLOW_THREADS
  st = rf_store_verify(d, on_bad, &acc, &bad, err, sizeof err);
  /* A sound coarse level: is it the mean of the level above (when that one
   * is sound too)? */
  rf_store *above = NULL;
  if (st == RF_OK && in.level > 0 && filter &&
      rf_store_open_level(&above, rf_store_path(d), in.level - 1, NULL, NULL, 0) == RF_OK)
    st = rf_store_verify_filter(above, d, on_bad, &acc, &bad, err, sizeof err);
  rf_store_close(&above);
  rf_store_close(&d);
  Py_END_ALLOW_THREADS
  PyObject *list = PyList_New(acc.n);
  for (int i = 0; list && i < acc.n; i++) {
    PyObject *t = Py_BuildValue("(Lss)", (long long)acc.cells[i].cell,
                                rf_status_name(acc.cells[i].st), acc.cells[i].line);
    if (!t) Py_CLEAR(list);
    else PyList_SetItem(list, i, t);
  }
  free(acc.cells);
  if (!list) return NULL;
  return Py_BuildValue("(iLLNs)", (int)st, (long long)total, (long long)bad, list,
                       err[0] ? err : rf_strerror(st));
}

/* store_build(path, source, cell, zstd_level, threads, dims, dtype, spacing,
 * levels, level): source a 3-D buffer (spacing applies) or a path any reader
 * opens (dims, dtype, spacing are raw hints; level its resolution level);
 * levels the store's (RF_STORE_LEVELS_AUTO = -1). */
static PyObject *store_build(PyObject *self, PyObject *args) {
  PyObject *dst_o, *src, *dims, *dtype, *spacing;
  int cell, zstd_level, threads, levels, level;
  (void)self;
  if (!PyArg_ParseTuple(args, "OOiiiOOOii", &dst_o, &src, &cell, &zstd_level, &threads, &dims,
                        &dtype, &spacing, &levels, &level))
    return NULL;
  PyObject *dst = fs_path(dst_o);
  if (!dst) return NULL;
  rf_store_writer_settings ws;
  rf_store_writer_settings_default(&ws);
  ws.cell = cell;
  ws.zstd_level = zstd_level;
  ws.threads = threads;
  ws.levels = levels;
  const char *out_path = PyBytes_AsString(dst);
  char err[ERRLEN] = "";
  rf_status st = RF_OK;
  rf_store_writer *w = NULL;
  if (is_buffer(src)) {
    Py_buffer view;
    rf_volume_info info;
    if (get_spaced_buffer(src, spacing, &view, &info) != 0) {
      Py_DECREF(dst);
      return NULL;
    }
    int contiguous = PyBuffer_IsContiguous(&view, 'C');
    Py_BEGIN_ALLOW_THREADS
    st = rf_store_writer_open(&w, out_path, &info, &ws, err, sizeof err);
    if (st == RF_OK && contiguous) {
      /* the writer reads the array's own memory */
      st = rf_store_writer_put(w, view.buf, info.dims[2], err, sizeof err);
    } else if (st == RF_OK) {
      size_t plane = (size_t)info.dims[0] * (size_t)info.dims[1] * rf_dtype_size(info.dtype);
      char *buf = malloc(plane * SLAB_PLANES);
      if (!buf) st = RF_ENOMEM, snprintf(err, sizeof err, "out of memory for a slab");
      for (int64_t z = 0; st == RF_OK && z < info.dims[2]; z += SLAB_PLANES) {
        int64_t nz = info.dims[2] - z < SLAB_PLANES ? info.dims[2] - z : SLAB_PLANES;
        copy_planes(&view, z, nz, buf);
        st = rf_store_writer_put(w, buf, nz, err, sizeof err);
      }
      free(buf);
    }
    if (st == RF_OK) st = rf_store_writer_finish(w, err, sizeof err);
    rf_store_writer_close(&w);
    Py_END_ALLOW_THREADS
    PyBuffer_Release(&view);
  } else {
    rf_read_hints h;
    if (make_hints(dims, dtype, spacing, &h) != 0) {
      Py_DECREF(dst);
      return NULL;
    }
    h.level = level;
    PyObject *in_path = fs_path(src);
    if (!in_path) {
      Py_DECREF(dst);
      return NULL;
    }
    const char *ip = PyBytes_AsString(in_path);
    Py_BEGIN_ALLOW_THREADS
    rf_volume_slabs *in = NULL;
    void *buf = NULL;
    st = rf_volume_slabs_open(ip, &h, &in, err, sizeof err);
    if (st == RF_OK) {
      const rf_volume_info *info = rf_volume_slabs_info(in);
      size_t plane = (size_t)info->dims[0] * (size_t)info->dims[1] * rf_dtype_size(info->dtype);
      st = rf_store_writer_open(&w, out_path, info, &ws, err, sizeof err);
      if (st == RF_OK && !(buf = malloc(plane * SLAB_PLANES)))
        st = RF_ENOMEM, snprintf(err, sizeof err, "%s: out of memory for a slab", ip);
      for (int64_t z = 0; st == RF_OK && z < info->dims[2]; z += SLAB_PLANES) {
        int64_t nz = info->dims[2] - z < SLAB_PLANES ? info->dims[2] - z : SLAB_PLANES;
        st = rf_volume_slabs_read(in, nz, buf, err, sizeof err);
        if (st == RF_OK) st = rf_store_writer_put(w, buf, nz, err, sizeof err);
      }
      if (st == RF_OK) st = rf_store_writer_finish(w, err, sizeof err);
    }
    free(buf);
    rf_store_writer_close(&w);
    rf_volume_slabs_close(&in);
    Py_END_ALLOW_THREADS
    Py_DECREF(in_path);
  }
  Py_DECREF(dst);
  if (st != RF_OK) return raise_status(st, err);
  Py_RETURN_NONE;
}

static PyObject *cores(PyObject *self, PyObject *unused) {
  (void)self, (void)unused;
  return PyLong_FromLong(online_cores());
}

static PyObject *providers(PyObject *self, PyObject *unused) {
  (void)self, (void)unused;
  PyObject *list = PyList_New(0);
  for (int i = 0; list; i++) {
    const rf_provider_entry *e = rf_provider_entry_at(i);
    if (!e) break;
    PyObject *t = Py_BuildValue("(ssO)", e->name, e->summary ? e->summary : "",
                                (e->methods && e->source_open) ? Py_True : Py_False);
    if (!t || PyList_Append(list, t) != 0) Py_CLEAR(list);
    Py_XDECREF(t);
  }
  return list;
}

static PyMethodDef module_methods[] = {
    {"_set_error_classes", set_error_classes, METH_VARARGS, NULL},
    {"presets", presets, METH_NOARGS, "[(name, description)] of the named transfer functions"},
    {"check_tf", check_tf, METH_VARARGS, "Parse a transfer-function spec, raising on error."},
    {"status_name", status_name, METH_VARARGS, "(name, sentence) of a status code"},
    {"dataset", dataset, METH_VARARGS, "dataset(name, x, y, z) -> bytearray of uint8"},
    {"read_volume", read_volume, METH_VARARGS,
     "read_volume(path, dims, dtype, spacing) -> (bytearray, (x, y, z), dtype, spacing)"},
    {"store_info", store_info, METH_VARARGS, "store_info(path) -> dict"},
    {"store_verify", store_verify, METH_VARARGS,
     "store_verify(path, level) -> (status, cells_total, bad, [(cell, status, line)], line)"},
    {"store_build", store_build, METH_VARARGS,
     "store_build(path, source, cell, zstd_level, threads, dims, dtype, spacing, levels, level)"},
    {"input_levels", input_levels, METH_VARARGS,
     "input_levels(path, dims, dtype, spacing) -> [((x, y, z), spacing)] or None"},
    {"level_pick", level_pick, METH_VARARGS,
     "level_pick(projection, zoom, fov, width, height, extent, spacings) -> level"},
    {"shadow_level_for", shadow_level_for, METH_VARARGS,
     "shadow_level_for((x, y, z)) -> the light level rf-render's --shadow-level=auto asks for"},
    {"cores", cores, METH_NOARGS, "online cores (rf-render's default worker count)"},
    {"providers", providers, METH_NOARGS, "[(name, summary, runs_in_process)]"},
    {NULL, NULL, 0, NULL}};

static struct PyModuleDef module_def = {PyModuleDef_HEAD_INIT, "_rayfront",
                                        "The C binding under the rayfront package.", -1,
                                        module_methods, NULL, NULL, NULL, NULL};

PyMODINIT_FUNC PyInit__rayfront(void) {
  PyObject *m = PyModule_Create(&module_def);
  if (!m) return NULL;
  PyObject *tp = PyType_FromSpec(&renderer_spec);
  if (!tp || PyModule_AddObjectRef(m, "_Renderer", tp) != 0 ||
      PyModule_AddStringConstant(m, "version", RF_VERSION_STRING) != 0 ||
      PyModule_AddIntConstant(m, "TF_TABLE", RF_TF_TABLE) != 0 ||
      PyModule_AddIntConstant(m, "DEFAULT_CELL", RF_DEFAULT_CELL) != 0) {
    Py_XDECREF(tp);
    Py_DECREF(m);
    return NULL;
  }
  Py_DECREF(tp);
  return m;
}
