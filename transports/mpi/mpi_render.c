/* One rank's share of a render and the gather to rank 0. Each rank renders
 * its own stripes (rows y with (y / stripe) % ranks == rank, the engine's
 * dealing) into a full-size image, then only those rows travel: rank 0
 * receives every rank's rows with one MPI_Igatherv of whole rows and puts
 * them where they belong, so the assembled image is bit for bit what the
 * ranks computed. Gathers never block in MPI: they serve peers while they
 * wait, so they may run from a layer hook while other ranks still sweep. The worker stats travel as bytes (ranks share one binary
 * layout). Every outcome is agreed on, so no rank waits on a failed one. */
#include <limits.h>
#include <stdlib.h>
#include <string.h>

#include "mpi/mpi_internal.h"
#include "rf_internal.h"

/* Render, then always finish: peers may still need our cells. */
static rf_status render_local(rf_mpi *m, const rf_render_settings *s, rf_image *img,
                              rf_worker_stats *st) {
  rf_provider *p = NULL;
  rf_mpi_config cfg = {m};
  rf_status r = rf_provider_open(&p, &rf_mpi_methods, &cfg);
  if (r == RF_OK) r = rf_worker_render(s, p, m->rank, img, st);
  rf_status f = rf_mpi_finish(m);
  rf_provider_close(&p);
  return r != RF_OK ? r : f;
}

static void copy_rows(const rf_render_settings *s, rf_image *img, const int32_t *rows, int n,
                      int f0, int nf, float *buf, int pack) {
  size_t row = (size_t)s->width * 4;
  for (int f = f0; f < f0 + nf; f++)
    for (int i = 0; i < n; i++, buf += row) {
      float *px = rf_image_frame(img, f) + (size_t)rows[i] * row;
      if (pack) memcpy(buf, px, row * sizeof *px);
      else memcpy(px, buf, row * sizeof *px);
    }
}

/* Agree on a local failure without a blocking collective: peers may still be
 * sweeping and need this rank to serve them. */
static rf_status agree_serving(rf_mpi *m, rf_status st) {
  int mine = (int)st, worst = 0; /* statuses are negative: the minimum is a failure */
  MPI_Request req;
  if (MPI_Iallreduce(&mine, &worst, 1, MPI_INT, MPI_MIN, m->comm, &req) != MPI_SUCCESS)
    return RF_EPEER;
  rf_status w = rf_mpi_wait_serving(m, &req);
  return w == RF_EPEER ? w : (rf_status)worst;
}

typedef struct gather {
  int *counts, *displs;
  int32_t *rows;
  float *mine, *all;
  MPI_Datatype rowt;
} gather;

static rf_status gather_alloc(gather *g, rf_mpi *m, const rf_render_settings *s, int nf) {
  size_t rowb = (size_t)s->width * 4 * sizeof(float);
  g->counts = malloc((size_t)m->size * sizeof *g->counts);
  g->displs = malloc((size_t)m->size * sizeof *g->displs);
  g->rows = malloc(((size_t)s->height + 1) * sizeof *g->rows);
  if (!g->counts || !g->displs || !g->rows) return RF_ENOMEM;
  for (int r = 0, at = 0; r < m->size; r++) {
    g->counts[r] = rf_render_stripe_rows(s, r, NULL) * nf;
    g->displs[r] = at;
    at += g->counts[r];
  }
  g->mine = malloc((size_t)g->counts[m->rank] * rowb + 1);
  if (m->rank == 0) g->all = malloc((size_t)s->height * (size_t)nf * rowb);
  if (!g->mine || (m->rank == 0 && !g->all)) return RF_ENOMEM;
  if (MPI_Type_contiguous(s->width * 4, MPI_FLOAT, &g->rowt) != MPI_SUCCESS ||
      MPI_Type_commit(&g->rowt) != MPI_SUCCESS)
    return RF_EPEER;
  return RF_OK;
}

static void gather_free(gather *g) {
  if (g->rowt != MPI_DATATYPE_NULL) MPI_Type_free(&g->rowt);
  free(g->counts);
  free(g->displs);
  free(g->rows);
  free(g->mine);
  free(g->all);
}

rf_status rf_mpi_gather_frames(rf_mpi *m, const rf_render_settings *s, rf_image *img, int f0,
                               int nf) {
  gather g = {0};
  MPI_Request req;
  if (!m || !s || !img || f0 < 0 || nf < 1 || f0 + nf > rf_image_frames(img)) return RF_EINVAL;
  g.rowt = MPI_DATATYPE_NULL;
  rf_render_settings s2 = *s;
  s2.workers = m->size;
  rf_status st = agree_serving(m, gather_alloc(&g, m, &s2, nf));
  if (st != RF_OK) goto done;
  int n = rf_render_stripe_rows(&s2, m->rank, g.rows);
  copy_rows(&s2, img, g.rows, n, f0, nf, g.mine, 1);
  if (MPI_Igatherv(g.mine, g.counts[m->rank], g.rowt, g.all, g.counts, g.displs, g.rowt, 0,
                   m->comm, &req) != MPI_SUCCESS) {
    st = RF_EPEER;
    goto done;
  }
  st = rf_mpi_wait_serving(m, &req);
  for (int r = 0; st == RF_OK && m->rank == 0 && r < m->size; r++) {
    int k = rf_render_stripe_rows(&s2, r, g.rows);
    float *from = g.all + (size_t)g.displs[r] * (size_t)s2.width * 4;
    copy_rows(&s2, img, g.rows, k, f0, nf, from, 0);
  }
done:
  gather_free(&g);
  return st;
}

rf_status rf_mpi_layer_sync(rf_mpi *m, int layer, int *stop) {
  int gone = layer < 0;
  MPI_Request req;
  if (!m || !stop) return RF_EINVAL;
  *stop = 1;
  if (MPI_Iallreduce(&gone, stop, 1, MPI_INT, MPI_MAX, m->comm, &req) != MPI_SUCCESS)
    return RF_EPEER;
  return rf_mpi_wait_serving(m, &req);
}

static rf_status gather_stats(rf_mpi *m, const rf_worker_stats *st, rf_worker_stats *all) {
  int n = (int)sizeof *st;
  if (MPI_Gather(st, n, MPI_BYTE, all, n, MPI_BYTE, 0, m->comm) != MPI_SUCCESS) return RF_EPEER;
  return RF_OK;
}

/* Arguments and image: checked on every rank, agreed before anyone renders. */
static rf_status prepare(rf_mpi *m, const rf_render_settings *s, rf_image *img,
                         rf_worker_stats *per_worker, rf_image **local, char *eb, size_t el) {
  rf_status st = rf_render_settings_check(s, eb, el);
  if (st == RF_OK && (int64_t)s->height * s->frames > INT_MAX)
    st = rf__errf(eb, el, RF_EOVERFLOW, "%d rows x %d frames are too many to gather",
                  s->height, s->frames);
  if (st == RF_OK && m->rank == 0 && (!img || !per_worker))
    st = rf__errf(eb, el, RF_EINVAL, "rank 0 needs an image and per-worker stats");
  if (st == RF_OK && img &&
      (rf_image_width(img) != s->width || rf_image_height(img) != s->height ||
       rf_image_frames(img) != s->frames))
    st = rf__errf(eb, el, RF_EINVAL, "image is not %dx%d x %d frames", s->width, s->height,
                  s->frames);
  if (st == RF_OK && !img) {
    st = rf_image_create(local, s->width, s->height, s->frames);
    if (st != RF_OK) rf__errf(eb, el, st, "image: %s", rf_strerror(st));
  }
  return rf__mpi_agreed(m, st, eb, el);
}

rf_status rf_mpi_render(rf_mpi *m, const rf_render_settings *s, rf_image *img,
                        rf_worker_stats *per_worker, char *errbuf, size_t errlen) {
  rf_image *local = NULL;
  rf_worker_stats mine;
  if (!m || !s) return RF_EINVAL;
  if (errbuf && errlen) errbuf[0] = '\0';
  rf_render_settings s2 = *s;
  s2.workers = m->size;
  rf_status st = prepare(m, &s2, img, per_worker, &local, errbuf, errlen);
  if (st == RF_OK && m->finished) st = rf_mpi_restart(m); /* a second render */
  if (st != RF_OK) goto done;
  rf_image *mine_img = local ? local : img;
  st = render_local(m, &s2, mine_img, &mine);
  if (m->peer_dead) { /* agreeing would wait for the silent rank: the caller aborts */
    st = rf__errf(errbuf, errlen, RF_EPEER, "%s", m->peer_msg);
    goto done;
  }
  if (st != RF_OK) rf__errf(errbuf, errlen, st, "rendering failed: %s", rf_strerror(st));
  st = rf__mpi_agreed(m, st, errbuf, errlen);
  if (st == RF_OK) st = rf_mpi_gather_frames(m, &s2, mine_img, 0, s2.frames);
  if (st == RF_OK) st = gather_stats(m, &mine, per_worker);
  if (st != RF_OK && errbuf && errlen && !errbuf[0])
    rf__errf(errbuf, errlen, st, "gathering the image: %s", rf_strerror(st));
done:
  rf_image_close(&local);
  return st;
}
