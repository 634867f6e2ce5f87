/* Views, rays and the cell walk (a 3D DDA over cells), and the render
 * context they share (view.c, render.c).
 *
 * Invariant 1 lives here (docs/design.md, Invariants): a ray's samples sit at t_k = k * dt from the ray's
 * origin, for k in [ceil(t_enter/dt), ceil(t_exit/dt)); a cell visit owns the
 * samples whose k lies between the ceilings of its entry and exit t, so every
 * traversal takes the same samples, in the same order, with the same code.
 * A sample's voxel position is exact integer (fixed-point) arithmetic on
 * per-ray constants set once at ray start, so it is a pure function of
 * (ray, k): stepping it sample by sample gives the same bits as computing it
 * afresh, whatever the cell boundaries.
 */
#ifndef RAYFRONT_RAY_H
#define RAYFRONT_RAY_H

#include <float.h>
#include <math.h>
#include <stdint.h>
#include <string.h>

#include "rf_internal.h"

/* ---- views (view.c) ---- */
typedef struct rf__view {
  int perspective;
  int width, height;
  double centre[3];
  double dir[3], right[3], up[3]; /* unit; dir points from the eye into the scene */
  double eye[3];                  /* perspective eye / parallel plane centre */
  double pix;                     /* parallel: world size of a pixel */
  double tan_half;                /* perspective: tan(fov/2) / zoom */
  double back;                    /* parallel: origin plane distance behind centre */
} rf__view;

/* The FTBL key function of a view (ftbl.c): parallel, the sign-weighted sum of
 * cell indices; perspective, the L1 index distance from the eye's cell. Two
 * views with equal key functions have the same front-to-back order. */
typedef struct rf__keyfn {
  int perspective;
  int sign[3];
  int64_t eye_cell[3];
} rf__keyfn;

void rf__view_setup(rf__view *v, const rf_camera *cam, const rf_grid *g, int width, int height);
/* The ray of pixel (x, y): origin o, unit direction d (inline: once per
 * pixel of every frame). */
static inline void rf__view_ray(const rf__view *v, int x, int y, double o[3], double d[3]) {
  double u = (double)x + 0.5 - 0.5 * (double)v->width;
  double w = 0.5 * (double)v->height - (double)y - 0.5;
  if (v->perspective) {
    double sc = v->tan_half / (0.5 * (double)v->height), n2 = 0;
    for (int a = 0; a < 3; a++) {
      d[a] = v->dir[a] + sc * (u * v->right[a] + w * v->up[a]);
      n2 += d[a] * d[a];
      o[a] = v->eye[a];
    }
    double inv = 1.0 / sqrt(n2);
    for (int a = 0; a < 3; a++) d[a] *= inv;
  } else {
    for (int a = 0; a < 3; a++) {
      o[a] = v->centre[a] + v->pix * (u * v->right[a] + w * v->up[a]) - v->back * v->dir[a];
      d[a] = v->dir[a];
    }
  }
}
void rf__frame_camera(const rf_render_settings *s, int frame, rf_camera *out);
void rf__view_keyfn(const rf__view *v, const rf_grid *g, rf__keyfn *kf);
/* The key function of frame `frame` of a render (its camera, its view). */
void rf__frame_keyfn(const rf_render_settings *s, const rf_grid *g, int frame, rf__keyfn *kf);
int rf__keyfn_equal(const rf__keyfn *a, const rf__keyfn *b);

/* ---- rays and the cell walk (view.c) ---- */
/* Fixed-point sample positions: voxel coordinate u = p / spacing - 0.5 plus
 * RF__FIX_BIAS (so u > 0 for every sample in the box), times 2^RF__FIX_BITS,
 * in uint64 (wrapping arithmetic; a negative step is its two's complement). */
#define RF__FIX_BITS 32
#define RF__FIX_BIAS 8

/* What a ray takes from its direction alone (rf__ray_dir): the same for
 * every ray of a parallel view, which share one. */
typedef struct rf__raydir {
  double d[3], inv_d[3]; /* inv_d: 1 / d, 0 where d is 0 */
  int64_t du[3];         /* fixed-point step per sample */
  double inv_du[3];      /* 1 / |du|, 0 where du is 0: the first guess of
                          * rf__steps_up / rf__steps_down */
  int8_t step[3];
} rf__raydir;

/* Samples from fixed-point position u, stepping by d > 0 (|du|), to a
 * bound n = v - u (or u - v) away, exactly: ceil(n / d) and floor(n / d).
 * The double product n * inv (inv = 1 / d, rf__raydir.inv_du) is within one
 * of the quotient (n < 2^53), and the integer products settle it, so no
 * 64-bit division runs. */
static inline int64_t rf__steps_up(uint64_t n, uint64_t d, double inv) {
  int64_t m = (int64_t)((double)n * inv); /* truncated: no ceil call */
  while (m > 0 && (uint64_t)(m - 1) * d >= n) m--;
  while ((uint64_t)m * d < n) m++;
  return m;
}
static inline int64_t rf__steps_down(uint64_t n, uint64_t d, double inv) {
  int64_t m = (int64_t)((double)n * inv);
  while (m > 0 && (uint64_t)m * d > n) m--;
  while ((uint64_t)(m + 1) * d <= n) m++;
  return m;
}

/* 136 bytes; hot fields first: the first 64 (one line) are what the sort
 * and the kernel read, with the direction (a parallel view's, one per
 * frame, stays in L1). */
typedef struct rf__ray {
  uint64_t u0[3];  /* fixed-point position of sample k0 */
  const rf__raydir *dir; /* d, 1 / d, du and step, kept by the ray's owner
                          * while the ray lives (rf__ray_start_dir) */
  int32_t k0;      /* the first sample index (set by rf__ray_start) */
  int32_t k, kend; /* next sample index; end of the current cell's samples */
  int32_t c[3];    /* current cell */
  int32_t pixel;   /* y * width + x */
  int32_t frame;
  float rgba[4];
  double tnext[3]; /* t of the next cell-face crossing on each axis */
  double texit;    /* t where the ray leaves the volume box */
  double o[3];
} rf__ray;
_Static_assert(sizeof(rf__ray) == 136, "the ray's layout (the comment above)");

/* Shared, read-only data of one render at one worker. */
typedef struct rf__ctx {
  const rf_render_settings *s;
  rf_grid g;
  double cw[3];        /* world size of a cell per axis */
  double inv_cw[3];    /* 1 / cw: a first guess of a ray's entry cell
                        * (rf__ray_start_dir), which corrects it */
  double inv_sp[3];    /* 1 / spacing */
  double box[3];       /* world box extent */
  double dt;
  const float *tf_tab;
  float tf_lo, tf_inv;
  uint8_t *empty;      /* per cell: 1 if skipped (NULL: none) */
  uint8_t *mixed;      /* per cell: not skipped, but its range may hold empty
                        * blocks (rf__tf_range_may_hold_empty; NULL: none) */
  float *grad;         /* shading: a cell's gradient field, 3 D^3 (NULL: none) */
  float light_ka, light_kd, light_ks, light_shine;
  /* The directional light (light.c; docs/design.md, "Light and shadows"):
   * lit replaces the headlight by light_dir, the unit direction towards the
   * light. With shadows, lgrid holds the transmittance towards the light at
   * every node of the light grid (nodes lres voxels apart, ln per axis, x
   * fastest), as 16-bit fractions of 65535; NULL without shadows. */
  int lit;
  double light_dir[3];
  float light_f[3];
  float *half;    /* lit parallel views: per frame, the half vector's
                   * direction (rf__light_half of the frame's ray direction) */
  int lres;
  float lres_inv;
  int64_t ln[3];
  /* The light from a coarser level (shadow_level L > 0; light.c): the
   * light grid is that of level L's grid, its nodes lres voxels of level L
   * apart, and an eye sample at level-0 voxel coordinate p reads it at
   * level-L coordinate (p + 0.5) lscale - 0.5. llevel is L in an eye
   * context, 0 at level 0 and in the light sweep's own context, whose grid
   * g is level L's (on_light_level set before rf__ctx_init). */
  int llevel, on_light_level;
  double lscale[3];
  float *own_tab; /* the light level's table (tf_tab points to it), or NULL */
  /* The light segments (light.c): a node's light ray is sampled only up to
   * the next node plane towards the light along laxis (lstep = +1 or -1),
   * which it reaches at t = ltq, where it is offset lslope[b] voxels on the
   * other axes; the rest of its transmittance comes from that plane. */
  int laxis, lstep;
  double ltq, lslope[3];
  const uint16_t *lgrid;
  const struct rf__kernel *kern; /* the batch kernel's variant (kernel.h) */
  /* The one field the owner writes between batches: the block mask of the
   * cell a ray-front batch samples, while it does (rayfront.c; bit bx + nb
   * (by + nb bz) set: block empty, nb = ceil(D / RF__BLOCK) blocks a side),
   * else NULL. The shaded lanes build their gradient field only for the
   * voxels of blocks that are not empty (kernel/x86_lanes.h). */
  const uint64_t *cell_mask;
} rf__ctx;

/* The edge in voxels of the blocks that skipping inside a cell uses. */
#define RF__BLOCK 4

/* Fill everything but the grid (x->g, set first) from the settings: cell
 * sizes, the box, the prepared tf table, the lights. RF_ERANGE if sample
 * indices could overflow. Shared by the engine and the reference caster. */
rf_status rf__ctx_init(rf__ctx *x, const rf_render_settings *s);

/* The light (light.c): lit, the direction, the light grid's spacing and
 * size from the settings (x->g set first); the grid itself is the light
 * sweep's (rf__light_run) or the reference's. */
rf_status rf__light_setup(rf__ctx *x, const rf_render_settings *s);
/* The light sweep's context at shadow_level L > 0: level L's grid, and its
 * own step, 2^L times the eye's (half a voxel of the level at the default
 * step), with every opacity of the table corrected for it. Shared by the
 * engine and the reference; rf__light_level_ctx_free releases it. */
rf_status rf__light_level_ctx(rf__ctx *xl, const rf_grid *g0, const rf_render_settings *s);
void rf__light_level_ctx_free(rf__ctx *xl);
/* The unit half vector between the light and the eye of a ray of direction
 * d, in float: every path computes it with this function (or reads a
 * frame's from x->half, which holds the same bits). */
void rf__light_half(const rf__ctx *x, const double d[3], float h[3]);

static inline int32_t rf__kb(const rf__ctx *x, double t) { return (int32_t)ceil(t / x->dt); }

/* Clip to the volume box and position the walk at the entry cell. Returns 0
 * if the ray misses the box (then only rgba, which is clear, k0, k, kend,
 * pixel, frame and next are set) or takes no sample. */
/* rd: the ray's direction record, filled here and kept by the caller while
 * the ray lives. */
int rf__ray_start(const rf__ctx *x, rf__ray *r, rf__raydir *rd, const double o[3],
                  const double d[3]);
/* rf__ray_start is rf__ray_dir then rf__ray_start_dir, so splitting them
 * (one record for every ray of a parallel view) changes no bit. */
void rf__ray_dir(const rf__ctx *x, const double d[3], rf__raydir *rd);
int rf__ray_start_dir(const rf__ctx *x, rf__ray *r, const double o[3], const rf__raydir *rd);
/* rf__ray_start_dir of two rays at once (bit 0: r0 starts, bit 1: r1), with
 * the same bits as two calls: the two-lane form for a pair of pixels (one
 * call's latency for two rays). (view.c) */
int rf__ray_start_dir2(const rf__ctx *x, rf__ray *r0, rf__ray *r1, const double o0[3],
                       const double o1[3], const rf__raydir *rd0, const rf__raydir *rd1);
/* 1 if rf__ray_start_dir would start the ray (it meets the box and takes a
 * sample there), from the fields it reads of x: g, box, dt. (view.c) */
int rf__ray_hits(const rf__ctx *x, const double o[3], const rf__raydir *rd);
/* Light ray of light-grid node node[3] (rd: the direction towards the
 * light): started like any ray from the node, its first sample k >= 1, its
 * transmittance 1 in rgba[0], and its end the node's segment (texit capped
 * where rf__light_upstream holds). 0 if it takes no sample. (light.c) */
int rf__light_start(const rf__ctx *x, const rf__raydir *rd, const int64_t node[3], rf__ray *r);
/* Whether node[3]'s segment ends inside the volume box, so that the rest of
 * its transmittance is read from the next node plane towards the light;
 * then v[3] is the voxel coordinate where its ray meets that plane. */
int rf__light_upstream(const rf__ctx *x, const int64_t node[3], double v[3]);
/* The samples of node[3]'s segment when it has an upstream: with h = ltq /
 * dt samples per plane and m the node's plane counted from the light's side,
 * floor((m + 1) h) - floor(m h), so that a chain of segments from the
 * light's side to plane m takes floor((m + 1) h) in all, the full march's
 * count to within one sample, and exactly h for an axis-aligned light whose
 * planes are a whole number of steps apart. */
int32_t rf__light_seg_samples(const rf__ctx *x, const int64_t node[3]);
/* The light grid from the segments' transmittance T[] (one per node, x
 * fastest; 1 for a node without samples), in place: plane by plane from the
 * light's side, T *= the next plane's T (bilinear where the ray meets it)
 * where rf__light_upstream holds; then stored as 16-bit fractions into grid
 * (one uint16 per node), which may be T's own memory: the values are then
 * packed into its first half, so a grid costs 4 bytes a node at its peak,
 * not 6. The engine and the reference both finish with it. */
void rf__light_combine(const rf__ctx *x, float *T, void *grid);
/* Move to the next cell; 0 when the ray has left the volume. */
int rf__ray_step(const rf__ctx *x, rf__ray *r);
/* Move to the first cell at or after the current one that owns at least one
 * sample and is not skipped. 0 if there is none. */
int rf__ray_seek(const rf__ctx *x, rf__ray *r);
/* rf_grid_cell_id, inline. */
static inline int64_t rf__cell_id(const rf__ctx *x, const int32_t c[3]) {
  return (int64_t)c[0] + (int64_t)x->g.ncells[0] * ((int64_t)c[1] + (int64_t)x->g.ncells[1] * c[2]);
}
static inline int64_t rf__ray_cell(const rf__ctx *x, const rf__ray *r) {
  return rf__cell_id(x, r->c);
}

/* A face's t on axis a alone, for cell index ca on it (s = step[a] != 0,
 * oa = o[a], inv = inv_d[a]): it depends on nothing else. */
static inline double rf__face_t_axis(const rf__ctx *x, double oa, double inv, int s, int32_t ca,
                                     int a) {
  return ((double)(ca + (s > 0)) * x->cw[a] - oa) * inv;
}

/* The cell walk on explicit state (c, tnext, k, kend) of ray r: the ray's
 * own fields (rf__ray_step, rf__ray_seek) or a copy that runs ahead of the
 * ray (the ray-front's marking cursor), so both see the same cells. One face
 * crossing: the nearest face (ties to the lower axis), chosen without
 * branches; the face's t is recomputed from its index, never accumulated, so
 * it is a pure function of the cell. Sets *tcross to the t of the crossing;
 * 0 when the ray leaves the volume instead. */
static inline int rf__walk_cross_at(const rf__ctx *x, const double o[3], const double inv_d[3],
                                    const int8_t step[3], double texit, int32_t c[3],
                                    double tn[3], double *tcross) {
  const double t0 = tn[0], t1 = tn[1], t2 = tn[2];
  int a = t1 < t0;
  double tm = a ? t1 : t0;
  a = t2 < tm ? 2 : a;
  tm = t2 < tm ? t2 : tm;
  if (tm >= texit) return 0; /* also every axis with d == 0 (tnext DBL_MAX) */
  const int s = step[a];
  const int32_t ca = c[a] + s;
  if ((uint32_t)ca >= (uint32_t)x->g.ncells[a]) return 0;
  c[a] = ca;
  tn[a] = rf__face_t_axis(x, o[a], inv_d[a], s, ca, a);
  *tcross = tm;
  return 1;
}

/* t of the face through which a ray from o (1 / d, signs step) leaves cell
 * c along axis a (DBL_MAX if it never does): what rf__walk_cross_at keeps in
 * tn[a]. */
static inline double rf__face_t_at(const rf__ctx *x, const double o[3], const double inv_d[3],
                                   const int8_t step[3], const int32_t c[3], int a) {
  const int s = step[a];
  if (s == 0) return DBL_MAX;
  return rf__face_t_axis(x, o[a], inv_d[a], s, c[a], a);
}

/* The same for ray r. */
static inline double rf__face_t(const rf__ctx *x, const rf__ray *r, const int32_t c[3], int a) {
  return rf__face_t_at(x, r->o, r->dir->inv_d, r->dir->step, c, a);
}

/* The same, with the ray's constants taken from the ray. */
static inline int rf__walk_cross(const rf__ctx *x, const rf__ray *r, int32_t c[3], double tn[3],
                                 double *tcross) {
  return rf__walk_cross_at(x, r->o, r->dir->inv_d, r->dir->step, r->texit, c, tn, tcross);
}

/* t where the walk leaves its current cell: the nearest face or the box. */
static inline double rf__walk_tout(double texit, const double tn[3]) {
  double t = texit;
  t = tn[0] < t ? tn[0] : t;
  t = tn[1] < t ? tn[1] : t;
  return tn[2] < t ? tn[2] : t;
}

/* Move to the next cell; its samples are [k, kend): k is the previous kend,
 * which is rf__kb of the crossing's t. */
static inline int rf__walk_step(const rf__ctx *x, const rf__ray *r, int32_t c[3], double tn[3],
                                int32_t *k, int32_t *kend) {
  double tc;
  if (!rf__walk_cross(x, r, c, tn, &tc)) return 0;
  *k = *kend;
  *kend = rf__kb(x, rf__walk_tout(r->texit, tn));
  return 1;
}

/* rf__ray_step then rf__ray_seek, inline, in one loop: the same cells and
 * the same [k, kend) on success (on 0 the walk state is left unspecified).
 * A skipped cell needs no rf__kb: the next kept cell's k is rf__kb of the
 * t where it is entered, which is what the skipped cells' kend chain ends
 * with. */
static inline int rf__ray_advance(const rf__ctx *x, rf__ray *r) {
  int32_t k = r->kend;
  int k_valid = 1; /* k is rf__kb of the next crossing's t */
  double tin;
  while (rf__walk_cross(x, r, r->c, r->tnext, &tin)) {
    if (x->empty && x->empty[rf__cell_id(x, r->c)]) {
      k_valid = 0;
      continue;
    }
    if (!k_valid) k = rf__kb(x, tin);
    int32_t kend = rf__kb(x, rf__walk_tout(r->texit, r->tnext));
    if (kend > k) {
      r->k = k;
      r->kend = kend;
      return 1;
    }
    k = kend;
    k_valid = 1;
  }
  return 0;
}

/* rf__ray_seek, inline: stay if the current cell owns a sample and is not
 * skipped, else rf__ray_advance (which is step then seek). */
static inline int rf__ray_seek_fast(const rf__ctx *x, rf__ray *r) {
  if (r->kend > r->k && !(x->empty && x->empty[rf__ray_cell(x, r)])) return 1;
  return rf__ray_advance(x, r);
}

/* Step until a cell owns a sample and is not skipped; 0 if none is left. */
static inline int rf__walk_seek(const rf__ctx *x, const rf__ray *r, int32_t c[3], double tn[3],
                                int32_t *k, int32_t *kend) {
  for (;;) {
    if (*kend > *k && !(x->empty && x->empty[rf__cell_id(x, c)])) return 1;
    if (!rf__walk_step(x, r, c, tn, k, kend)) return 0;
  }
}

#endif
