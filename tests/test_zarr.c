/* The Zarr reader against arrays written here (JSON by hand, chunks through
 * zlib, libzstd and libblosc): v2 and v3, every type, C and F order, v3
 * transpose, both byte orders, both chunk-key encodings and separators,
 * missing chunks and fill values, OME-Zarr levels with their scale as
 * spacing and a channel axis; exact voxels, slabs equal to the whole read,
 * a render equal to the NRRD of the same voxels, and the refusals with
 * their messages. */
#include "formats_util.h"
#include "bigfmt_util.h"

#include <zstd.h>
#ifdef RF_HAVE_BLOSC
#include <blosc.h>
#endif

enum { K_NONE, K_ZLIB, K_GZIP, K_ZSTD, K_BLOSC };
static const char *const v2_comp[] = {"null", "{\"id\": \"zlib\", \"level\": 5}", "{\"id\": \"gzip\", \"level\": 5}",
                                      "{\"id\": \"zstd\", \"level\": 3}",
                                      "{\"id\": \"blosc\", \"cname\": \"lz4\", \"clevel\": 5, \"shuffle\": 1, \"blocksize\": 0}"};
static const char *const v3_comp[] = {"", ", {\"name\": \"gzip\", \"configuration\": {\"level\": 5}}",
                                      ", {\"name\": \"gzip\", \"configuration\": {\"level\": 1}}",
                                      ", {\"name\": \"zstd\", \"configuration\": {\"level\": 3, \"checksum\": false}}",
                                      ", {\"name\": \"blosc\", \"configuration\": {\"cname\": \"zstd\", \"clevel\": 3, \"shuffle\": \"shuffle\", \"typesize\": 2, \"blocksize\": 0}}"};

typedef struct zspec {
  int v3, codec, big;
  int perm[4];    /* stored axis order (identity: C) */
  char sep;       /* '.' or '/' */
  int v2keys;     /* v3: the v2 chunk-key encoding */
  int64_t chunk[3];
  int skip_every; /* leave out every n-th chunk (0: none) */
  const char *fill; /* JSON */
  int lead;       /* a leading channel axis of this size (0: none); the volume is channel lead-1 */
} zspec;

static unsigned char *compress_chunk(int codec, const unsigned char *raw, size_t n, size_t w, size_t *out) {
  unsigned char *b = malloc(n * 2 + 1024);
  assert_non_null(b);
  if (codec == K_NONE) {
    memcpy(b, raw, n);
    *out = n;
  } else if (codec == K_ZLIB || codec == K_GZIP) {
    z_stream zs;
    memset(&zs, 0, sizeof zs);
    assert_int_equal(deflateInit2(&zs, 5, Z_DEFLATED, codec == K_GZIP ? 31 : 15, 8, Z_DEFAULT_STRATEGY), Z_OK);
    zs.next_in = (unsigned char *)raw, zs.avail_in = (uInt)n, zs.next_out = b, zs.avail_out = (uInt)(n * 2 + 1024);
    assert_int_equal(deflate(&zs, Z_FINISH), Z_STREAM_END);
    *out = zs.total_out;
    deflateEnd(&zs);
  } else if (codec == K_ZSTD) {
    *out = ZSTD_compress(b, n * 2 + 1024, raw, n, 3);
    assert_false(ZSTD_isError(*out));
  } else {
#ifdef RF_HAVE_BLOSC
    int r = blosc_compress_ctx(5, 1, w, n, raw, b, n * 2 + 1024, "lz4", 0, 1);
    assert_true(r > 0);
    *out = (size_t)r;
#else
    (void)w;
    fail();
#endif
  }
  return b;
}

static const char *v3_name(rf_dtype d) {
  return d == RF_DTYPE_UINT8 ? "uint8" : d == RF_DTYPE_UINT16 ? "uint16" : d == RF_DTYPE_INT16 ? "int16" : "float32";
}
static const char *v2_name(rf_dtype d, int big) {
  static char b[8];
  snprintf(b, sizeof b, "%c%s", d == RF_DTYPE_UINT8 ? '|' : big ? '>' : '<',
           d == RF_DTYPE_UINT8 ? "u1" : d == RF_DTYPE_UINT16 ? "u2" : d == RF_DTYPE_INT16 ? "i2" : "f4");
  return b;
}

/* Write v as a Zarr array in dir. */
static void write_zarr(const char *dir, const rf_volume *v, const zspec *s) {
  const rf_volume_info *in = rf_volume_get_info(v);
  size_t w = rf_dtype_size(in->dtype);
  int nd = s->lead ? 4 : 3;
  int64_t shape[4], ch[4];
  int o = s->lead ? 1 : 0;
  if (s->lead) shape[0] = s->lead, ch[0] = 1;
  shape[o] = in->dims[2], shape[o + 1] = in->dims[1], shape[o + 2] = in->dims[0];
  for (int a = 0; a < 3; a++) ch[o + a] = s->chunk[a];
  mkdir(dir, 0700);
  char meta[4096], shp[128], chs[128], ord[64];
  if (nd == 4) {
    snprintf(shp, sizeof shp, "[%lld, %lld, %lld, %lld]", (long long)shape[0], (long long)shape[1], (long long)shape[2], (long long)shape[3]);
    snprintf(chs, sizeof chs, "[%lld, %lld, %lld, %lld]", (long long)ch[0], (long long)ch[1], (long long)ch[2], (long long)ch[3]);
    snprintf(ord, sizeof ord, "[%d, %d, %d, %d]", s->perm[0], s->perm[1], s->perm[2], s->perm[3]);
  } else {
    snprintf(shp, sizeof shp, "[%lld, %lld, %lld]", (long long)shape[0], (long long)shape[1], (long long)shape[2]);
    snprintf(chs, sizeof chs, "[%lld, %lld, %lld]", (long long)ch[0], (long long)ch[1], (long long)ch[2]);
    snprintf(ord, sizeof ord, "[%d, %d, %d]", s->perm[0], s->perm[1], s->perm[2]);
  }
  int ident = 1;
  for (int a = 0; a < nd; a++) ident &= s->perm[a] == a;
  if (s->v3) {
    char tr[128] = "";
    if (!ident) snprintf(tr, sizeof tr, "{\"name\": \"transpose\", \"configuration\": {\"order\": %s}}, ", ord);
    snprintf(meta, sizeof meta,
             "{\"zarr_format\": 3, \"node_type\": \"array\", \"shape\": %s, \"data_type\": \"%s\",\n"
             " \"chunk_grid\": {\"name\": \"regular\", \"configuration\": {\"chunk_shape\": %s}},\n"
             " \"chunk_key_encoding\": {\"name\": \"%s\", \"configuration\": {\"separator\": \"%c\"}},\n"
             " \"fill_value\": %s, \"codecs\": [%s{\"name\": \"bytes\", \"configuration\": {\"endian\": \"%s\"}}%s],\n"
             " \"attributes\": {}}\n",
             shp, v3_name(in->dtype), chs, s->v2keys ? "v2" : "default", s->sep, s->fill ? s->fill : "0", tr,
             s->big ? "big" : "little", v3_comp[s->codec]);
  } else {
    snprintf(meta, sizeof meta,
             "{\"zarr_format\": 2, \"shape\": %s, \"chunks\": %s, \"dtype\": \"%s\", \"compressor\": %s,\n"
             " \"fill_value\": %s, \"order\": \"%s\", \"filters\": null, \"dimension_separator\": \"%c\"}\n",
             shp, chs, v2_name(in->dtype, s->big), v2_comp[s->codec], s->fill ? s->fill : "0",
             ident ? "C" : "F", s->sep);
  }
  char p[1400];
  snprintf(p, sizeof p, "%s/%s", dir, s->v3 ? "zarr.json" : ".zarray");
  rft_write(p, meta, strlen(meta), NULL, 0);
  /* chunks */
  int64_t nc[4], cnt = 1;
  for (int a = 0; a < nd; a++) nc[a] = (shape[a] + ch[a] - 1) / ch[a], cnt *= nc[a];
  size_t celems = 1;
  for (int a = 0; a < nd; a++) celems *= (size_t)ch[a];
  unsigned char *raw = malloc(celems * w);
  assert_non_null(raw);
  for (int64_t c = 0; c < cnt; c++) {
    int64_t ci[4], rem = c;
    for (int a = nd - 1; a >= 0; a--) ci[a] = rem % nc[a], rem /= nc[a];
    if (s->skip_every && c % s->skip_every == 1) continue;
    memset(raw, 0, celems * w);
    /* stored strides: C order over perm */
    int64_t st[4], m = 1;
    for (int a = nd - 1; a >= 0; a--) st[s->perm[a]] = m, m *= ch[s->perm[a]];
    for (size_t e = 0; e < celems; e++) {
      int64_t l[4], r2 = (int64_t)e, g[4];
      for (int a = nd - 1; a >= 0; a--) l[a] = r2 % ch[a], r2 /= ch[a];
      int inside = 1;
      for (int a = 0; a < nd; a++) g[a] = ci[a] * ch[a] + l[a], inside &= g[a] < shape[a];
      if (!inside) continue;
      int64_t off = 0;
      for (int a = 0; a < nd; a++) off += l[a] * st[a];
      unsigned char *dst = raw + (size_t)off * w;
      if (s->lead && g[0] != s->lead - 1) {
        memset(dst, 0x11, w);
        continue;
      }
      memcpy(dst, bf_plane(v, g[o]) + ((size_t)g[o + 1] * (size_t)in->dims[0] + (size_t)g[o + 2]) * w, w);
      if (s->big) rf__swap_bytes(dst, 1, w);
    }
    size_t n = 0;
    unsigned char *b = compress_chunk(s->codec, raw, celems * w, w, &n);
    char key[128], *k = key;
    if (s->v3 && !s->v2keys) k += sprintf(k, "c%c", s->sep);
    for (int a = 0; a < nd; a++) {
      if (a) *k++ = s->sep;
      k += sprintf(k, "%lld", (long long)ci[a]);
    }
    snprintf(p, sizeof p, "%s/%s", dir, key);
    for (char *q = p + strlen(dir) + 1; *q; q++)
      if (*q == '/') {
        *q = 0;
        mkdir(p, 0700);
        *q = '/';
      }
    rft_write(p, b, n, NULL, 0);
    free(b);
  }
  free(raw);
}

#define NX 23
#define NY 18
#define NZ 13

static void test_v2_v3_codecs(void **state) {
  (void)state;
  static const rf_dtype types[] = {RF_DTYPE_UINT8, RF_DTYPE_UINT16, RF_DTYPE_INT16, RF_DTYPE_FLOAT32};
  int ncodec = 4;
#ifdef RF_HAVE_BLOSC
  ncodec = 5;
#endif
  for (size_t t = 0; t < 4; t++) {
    rf_volume *v = bf_volume(NX, NY, NZ, types[t]);
    for (int v3 = 0; v3 < 2; v3++)
      for (int c = 0; c < ncodec; c++) {
        zspec s = {v3, c, (c + (int)t) % 2, {0, 1, 2, 3}, c % 2 ? '/' : '.', v3 && c == 2, {5, 7, 8}, 0, NULL, 0};
        if (c == 3) s.perm[0] = 2, s.perm[2] = 0;                 /* F / transpose [2,1,0] */
        if (v3 && c == 1) s.perm[1] = 2, s.perm[2] = 1;           /* transpose [0,2,1] */
        char d[64];
        snprintf(d, sizeof d, "a%zu_%d_%d.zarr", t, v3, c);
        write_zarr(rft_path(d), v, &s);
        bf_same(rft_path(d), v, NULL);
        rft_remove_all(rft_path(d));
      }
    rf_volume_close(&v);
  }
}

static void test_fill_and_render(void **state) {
  (void)state;
  rf_volume *v = bf_volume(NX, NY, NZ, RF_DTYPE_UINT16);
  /* missing chunks hold the fill value */
  zspec s = {1, K_ZSTD, 0, {0, 1, 2, 3}, '/', 0, {4, 8, 8}, 3, "7", 0};
  write_zarr(rft_path("f.zarr"), v, &s);
  rf_volume *want = bf_volume(NX, NY, NZ, RF_DTYPE_UINT16);
  uint16_t *wd = rf_volume_data(want);
  int64_t nc[3] = {(NZ + 3) / 4, (NY + 7) / 8, (NX + 7) / 8};
  for (int64_t k = 0; k < NZ; k++)
    for (int64_t j = 0; j < NY; j++)
      for (int64_t i = 0; i < NX; i++) {
        int64_t c = ((k / 4) * nc[1] + j / 8) * nc[2] + i / 8;
        if (c % 3 == 1) wd[(k * NY + j) * NX + i] = 7;
      }
  bf_same(rft_path("f.zarr"), want, NULL);
  bf_render_same("f.zarr", "--spacing=1,1.25,1", want);
  rf_volume_close(&want);
  /* the same volume as v2, complete, renders like its NRRD */
  zspec s2 = {0, K_GZIP, 1, {0, 1, 2, 3}, '.', 0, {6, 6, 6}, 0, NULL, 0};
  write_zarr(rft_path("g.zarr"), v, &s2);
  bf_render_same("g.zarr", "--spacing=1,1.25,1", v);
  rf_volume_close(&v);
}

/* OME-Zarr: two levels, a channel axis, the scale as spacing. */
static void test_ome(void **state) {
  (void)state;
  rf_volume *l0 = rft_volume(NX, NY, NZ, RF_DTYPE_UINT8, 0.5);
  rf_volume *l1 = rft_volume(12, 9, 7, RF_DTYPE_UINT8, 1.0);
  for (int v3 = 0; v3 < 2; v3++) {
    const char *g = v3 ? "ome3.zarr" : "ome2.zarr";
    mkdir(rft_path(g), 0700);
    char p[1400];
    zspec s = {v3, K_ZSTD, 0, {0, 1, 2, 3}, '/', 0, {5, 8, 8}, 0, NULL, 2};
    snprintf(p, sizeof p, "%s/0", rft_path(g));
    write_zarr(p, l0, &s);
    snprintf(p, sizeof p, "%s/1", rft_path(g));
    write_zarr(p, l1, &s);
    const char *ms =
        "\"multiscales\": [{\"version\": \"0.4\", \"axes\": [{\"name\": \"c\", \"type\": \"channel\"},"
        " {\"name\": \"z\", \"type\": \"space\", \"unit\": \"micrometer\"}, {\"name\": \"y\", \"type\": \"space\"},"
        " {\"name\": \"x\", \"type\": \"space\"}],"
        " \"datasets\": [{\"path\": \"0\", \"coordinateTransformations\": [{\"type\": \"scale\", \"scale\": [1, 0.5, 0.625, 0.5]}]},"
        " {\"path\": \"1\", \"coordinateTransformations\": [{\"type\": \"scale\", \"scale\": [1, 1, 1.25, 1]}]}]}]";
    char meta[2048];
    if (v3)
      snprintf(meta, sizeof meta, "{\"zarr_format\": 3, \"node_type\": \"group\", \"attributes\": {\"ome\": {\"version\": \"0.5\", %s}}}", ms);
    else
      snprintf(meta, sizeof meta, "{%s}", ms);
    snprintf(p, sizeof p, "%s/%s", rft_path(g), v3 ? "zarr.json" : ".zattrs");
    rft_write(p, meta, strlen(meta), NULL, 0);
    if (!v3) {
      snprintf(p, sizeof p, "%s/.zgroup", rft_path(g));
      rft_write(p, "{\"zarr_format\": 2}", 18, NULL, 0);
    }
    rf_read_hints h;
    rf_read_hints_default(&h);
    h.channel = 1;
    bf_same(rft_path(g), l0, &h);
    h.level = 1;
    bf_same(rft_path(g), l1, &h);
    h.level = 2;
    char want[1400];
    snprintf(want, sizeof want, "%s: --level=2, but the multiscales have 2 levels (0..1)", rft_path(g));
    bf_refused(rft_path(g), &h, RF_ERANGE, want);
    h.level = 0, h.channel = 2;
    snprintf(want, sizeof want, "%s: --channel=2, but axis c has 2", rft_path(g));
    bf_refused(rft_path(g), &h, RF_ERANGE, want);
  }
  /* rf-render --level=1 renders level 1, at its scale */
  mkdir(rft_path("omer.zarr"), 0700);
  zspec s = {0, K_GZIP, 0, {0, 1, 2, 3}, '.', 0, {4, 8, 8}, 0, NULL, 0};
  char p[1400];
  snprintf(p, sizeof p, "%s/s0", rft_path("omer.zarr"));
  write_zarr(p, l0, &s);
  snprintf(p, sizeof p, "%s/s1", rft_path("omer.zarr"));
  write_zarr(p, l1, &s);
  const char *m = "{\"multiscales\": [{\"axes\": [\"z\", \"y\", \"x\"], \"datasets\": ["
                  "{\"path\": \"s0\", \"coordinateTransformations\": [{\"type\": \"scale\", \"scale\": [0.5, 0.625, 0.5]}]},"
                  "{\"path\": \"s1\", \"coordinateTransformations\": [{\"type\": \"scale\", \"scale\": [1, 1.25, 1]}]}]}]}";
  rft_write(rft_path("omer.zarr/.zattrs"), m, strlen(m), NULL, 0);
  bf_render_same("omer.zarr", "--level=1", l1);
  bf_render_same("omer.zarr", NULL, l0);
  /* --level=auto: level 1's largest spacing is 1.25; the box's diagonal is
   * 17.35, so a pixel of 16 across is 1.08 (level 0), at zoom 0.5 2.17. */
  const char *zooms[] = {"1", "0.5"};
  for (int i = 0; i < 2; i++) {
    rft_outcome r;
    char args[600], js[8192];
    snprintf(args, sizeof args, "--volume=D/omer.zarr --level=auto --zoom=%s --size=16 --quiet "
             "--output=D/auto.png --stats=D/auto.json", zooms[i]);
    rft_exec(rft_tool("rf-render"), args, rft_dir, &r);
    assert_int_equal(r.rc, 0);
    rft_slurp(rft_path("auto.json"), js, sizeof js);
    assert_non_null(strstr(js, i ? "\"level\": 1," : "\"level\": 0,"));
  }
  /* rf-brick build streams a level into a store holding its voxels */
  char cmd[3000];
  snprintf(cmd, sizeof cmd, "'%s/rf-brick' build '%s' -o '%s' --level=1 --cell=4 >/dev/null 2>&1",
           getenv("RF_TOOLS_DIR") ? getenv("RF_TOOLS_DIR") : "tools", rft_path("omer.zarr"), rft_path("l1.rfb"));
  assert_int_equal(rft_shell(cmd), 0);
  rf_volume *st = rft_read_ok(rft_path("l1.rfb"), NULL);
  fu_same_volume(st, l1);
  rf_volume_close(&st);
  rf_volume_close(&l0);
  rf_volume_close(&l1);
}

/* Volume (t, c) of the 5-D test image: the reference pattern, shifted. */
static rf_volume *tc_volume(int t, int c) {
  rf_volume *v = rft_volume(NX, NY, NZ, RF_DTYPE_UINT16, 1.0);
  uint16_t *d = rf_volume_data(v);
  for (size_t i = 0; i < (size_t)NX * NY * NZ; i++) d[i] = (uint16_t)(d[i] + 1000 * (3 * t + c + 1));
  return v;
}

/* An OME-Zarr 0.4 image with axes t (2), c (3), z, y, x: one uncompressed
 * chunk per (t, c), each a different volume. */
static void write_tc(const char *g) {
  char p[1400], meta[2048];
  mkdir(rft_path(g), 0700);
  snprintf(p, sizeof p, "%s/.zgroup", rft_path(g));
  rft_write(p, "{\"zarr_format\": 2}", 18, NULL, 0);
  const char *at = "{\"multiscales\": [{\"version\": \"0.4\", \"axes\": [{\"name\": \"t\", \"type\": \"time\"},"
                   " {\"name\": \"c\", \"type\": \"channel\"}, {\"name\": \"z\"}, {\"name\": \"y\"}, {\"name\": \"x\"}],"
                   " \"datasets\": [{\"path\": \"0\", \"coordinateTransformations\": [{\"type\": \"scale\","
                   " \"scale\": [1, 1, 1, 1.25, 1]}]}]}]}";
  snprintf(p, sizeof p, "%s/.zattrs", rft_path(g));
  rft_write(p, at, strlen(at), NULL, 0);
  snprintf(p, sizeof p, "%s/0", rft_path(g));
  mkdir(p, 0700);
  snprintf(meta, sizeof meta,
           "{\"zarr_format\": 2, \"shape\": [2, 3, %d, %d, %d], \"chunks\": [1, 1, %d, %d, %d], \"dtype\": \"<u2\","
           " \"compressor\": null, \"fill_value\": null, \"order\": \"C\", \"filters\": null}",
           NZ, NY, NX, NZ, NY, NX);
  snprintf(p, sizeof p, "%s/0/.zarray", rft_path(g));
  rft_write(p, meta, strlen(meta), NULL, 0);
  for (int t = 0; t < 2; t++)
    for (int c = 0; c < 3; c++) {
      rf_volume *v = tc_volume(t, c);
      snprintf(p, sizeof p, "%s/0/%d.%d.0.0.0", rft_path(g), t, c);
      rft_write(p, rf_volume_cdata(v), rf__volume_bytes(v), NULL, 0);
      rf_volume_close(&v);
    }
}

/* OME-Zarr axes t and c: every (t, c) reads as its own volume through the
 * hints, rf-render --time/--channel and rf-brick build; out of range, on a
 * volume without such an axis, or a bad value: one line each. */
static void test_time_channel(void **state) {
  (void)state;
  write_tc("tc.zarr");
  rf_read_hints h;
  rf_read_hints_default(&h);
  assert_int_equal(h.time, 0);
  assert_int_equal(h.channel, 0);
  for (int t = 0; t < 2; t++)
    for (int c = 0; c < 3; c++) {
      rf_volume *v = tc_volume(t, c);
      h.time = t, h.channel = c;
      bf_same(rft_path("tc.zarr"), v, &h);
      rf_volume_close(&v);
    }
  rf_volume *v = tc_volume(1, 2);
  bf_render_same("tc.zarr", "--time=1 --channel=2", v);
  rf_volume_close(&v);
  v = tc_volume(0, 0);
  bf_render_same("tc.zarr", NULL, v);
  rf_volume_close(&v);
  /* rf-brick build --time=1 --channel=1: the store holds that volume */
  char cmd[3000];
  const char *tools = getenv("RF_TOOLS_DIR") ? getenv("RF_TOOLS_DIR") : "tools";
  snprintf(cmd, sizeof cmd, "'%s/rf-brick' build '%s' -o '%s' --time=1 --channel=1 --cell=4 >/dev/null 2>&1",
           tools, rft_path("tc.zarr"), rft_path("tc.rfb"));
  assert_int_equal(rft_shell(cmd), 0);
  rf_volume *st = rft_read_ok(rft_path("tc.rfb"), NULL);
  v = tc_volume(1, 1);
  fu_same_volume(st, v);
  rf_volume_close(&st);
  rf_volume_close(&v);
  /* out of range, in the library and from both tools */
  char want[1400], err[2048];
  h.time = 2, h.channel = 0;
  snprintf(want, sizeof want, "%s: --time=2, but axis t has 2", rft_path("tc.zarr"));
  bf_refused(rft_path("tc.zarr"), &h, RF_ERANGE, want);
  h.time = 0, h.channel = 3;
  snprintf(want, sizeof want, "%s: --channel=3, but axis c has 3", rft_path("tc.zarr"));
  bf_refused(rft_path("tc.zarr"), &h, RF_ERANGE, want);
  assert_int_equal(bf_render("--volume=tc.zarr --channel=3 --quiet --size=16 --output=o.png", err, sizeof err), 1);
  assert_string_equal(err, "rf-render: tc.zarr: --channel=3, but axis c has 3\n");
  snprintf(cmd, sizeof cmd, "cd '%s' && '%s/rf-brick' build tc.zarr -o x.rfb --time=5 2>err.txt", rft_dir, tools);
  assert_int_equal(rft_shell(cmd), 1);
  rft_slurp(rft_path("err.txt"), err, sizeof err);
  assert_string_equal(err, "rf-brick: tc.zarr: --time=5, but axis t has 2\n");
  assert_int_equal(access(rft_path("x.rfb"), F_OK), -1);
  /* a Zarr array without such axes, another format */
  zspec s = {0, K_NONE, 0, {0, 1, 2, 3}, '.', 0, {4, 8, 8}, 0, NULL, 0};
  v = bf_volume(NX, NY, NZ, RF_DTYPE_UINT8);
  write_zarr(rft_path("flat.zarr"), v, &s);
  h.time = 0, h.channel = 1;
  snprintf(want, sizeof want, "%s: --channel=1, but the array has no axis c", rft_path("flat.zarr"));
  bf_refused(rft_path("flat.zarr"), &h, RF_ERANGE, want);
  char e[512];
  assert_int_equal(rf_volume_write_nrrd(v, rft_path("v.nrrd"), e, sizeof e), RF_OK);
  h.time = 1, h.channel = 0;
  snprintf(want, sizeof want, "%s: --time=1, but this file has no axis t (only Zarr and OME-Zarr arrays have t and c)",
           rft_path("v.nrrd"));
  bf_refused(rft_path("v.nrrd"), &h, RF_ERANGE, want);
  assert_int_equal(bf_render("--volume=v.nrrd --channel=2 --quiet --size=16 --output=o.png", err, sizeof err), 1);
  assert_string_equal(err, "rf-render: v.nrrd: --channel=2, but this file has no axis c (only Zarr and OME-Zarr arrays have t and c)\n");
  rf_volume_close(&v);
  /* bad values */
  assert_int_equal(bf_render("--volume=tc.zarr --channel=-1", err, sizeof err), 2);
  assert_string_equal(err, "rf-render: --channel: '-1' is not an integer in [0, 2147483647]\n");
  assert_int_equal(bf_render("--volume=tc.zarr --time=1x", err, sizeof err), 2);
  assert_string_equal(err, "rf-render: --time: '1x' is not an integer in [0, 2147483647]\n");
  snprintf(cmd, sizeof cmd, "cd '%s' && '%s/rf-brick' build tc.zarr -o x.rfb --channel=x 2>err.txt", rft_dir, tools);
  assert_int_equal(rft_shell(cmd), 2);
  rft_slurp(rft_path("err.txt"), err, sizeof err);
  assert_non_null(strstr(err, "rf-brick: bad --channel 'x'\n"));
}

/* The head of a v3 zarr.json for an 8x8x8 uint16 array, up to its codecs. */
#define V3_HEAD                                                                                    \
  "{\"zarr_format\": 3, \"node_type\": \"array\", \"shape\": [8, 8, 8], \"data_type\": \"uint16\","   \
  " \"chunk_grid\": {\"name\": \"regular\", \"configuration\": {\"chunk_shape\": [8, 8, 8]}},"         \
  " \"chunk_key_encoding\": {\"name\": \"default\"}, \"fill_value\": 0, \"codecs\": "

/* The array dir (made if need be) with metadata file name holding meta is
 * refused with st and the line "DIR/NAME: tail". */
static void meta_refused(const char *dir, const char *name, const char *meta, rf_status st,
                         const char *tail) {
  char file[1200], want[2600];
  mkdir(rft_path(dir), 0700);
  snprintf(file, sizeof file, "%s/%s", rft_path(dir), name);
  rft_write(file, meta, strlen(meta), NULL, 0);
  snprintf(want, sizeof want, "%s/%s: %s", rft_path(dir), name, tail);
  bf_refused(rft_path(dir), NULL, st, want);
}

/* Chunks that are whole planes (the row buffer is then the decoded chunk
 * itself, and an uncompressed chunk is read straight into it): every type,
 * both byte orders, v2 and v3, uncompressed and zstd, a short last row, a
 * missing row with its fill value, F order (which takes the copy), and a
 * truncated chunk after good rows. */
static void test_whole_plane_chunks(void **state) {
  (void)state;
  const rf_dtype types[] = {RF_DTYPE_UINT8, RF_DTYPE_UINT16, RF_DTYPE_INT16, RF_DTYPE_FLOAT32};
  for (size_t t = 0; t < 4; t++) {
    rf_volume *v = bf_volume(NX, NY, NZ, types[t]);
    for (int v3 = 0; v3 < 2; v3++)
      for (int c = 0; c < 2; c++) {
        zspec s = {v3, c ? K_ZSTD : K_NONE, (c + v3 + (int)t) % 2, {0, 1, 2, 3}, '.', 0, {4, NY, NX}, 0, NULL, 0};
        char d[64];
        snprintf(d, sizeof d, "w%zu_%d_%d.zarr", t, v3, c);
        write_zarr(rft_path(d), v, &s);
        bf_same(rft_path(d), v, NULL);
        rft_remove_all(rft_path(d));
        s.perm[0] = 2, s.perm[2] = 0; /* F order: x is not fastest in a chunk */
        write_zarr(rft_path(d), v, &s);
        bf_same(rft_path(d), v, NULL);
        rft_remove_all(rft_path(d));
      }
    rf_volume_close(&v);
  }
  /* chunk row 1 (planes 4..7) missing: the fill value there */
  rf_volume *v = bf_volume(NX, NY, NZ, RF_DTYPE_UINT16), *want = bf_volume(NX, NY, NZ, RF_DTYPE_UINT16);
  zspec s = {0, K_NONE, 0, {0, 1, 2, 3}, '.', 0, {4, NY, NX}, 3, "9", 0};
  write_zarr(rft_path("wf.zarr"), v, &s);
  uint16_t *wd = rf_volume_data(want);
  for (size_t i = (size_t)4 * NX * NY; i < (size_t)8 * NX * NY; i++) wd[i] = 9;
  bf_same(rft_path("wf.zarr"), want, NULL);
  rf_volume_close(&want);
  /* row 2 cut short: rows 0 and 1 read, then the one line */
  zspec s2 = {0, K_NONE, 0, {0, 1, 2, 3}, '.', 0, {4, NY, NX}, 0, NULL, 0};
  write_zarr(rft_path("wt.zarr"), v, &s2);
  char p[1400], line[1600];
  snprintf(p, sizeof p, "%s/2.0.0", rft_path("wt.zarr"));
  size_t n = 0;
  uint8_t *b = rft_read_file(p, &n);
  rft_write(p, b, n - 2, NULL, 0);
  free(b);
  snprintf(line, sizeof line, "%s: chunk 2.0.0: bad uncompressed data (want %zu bytes)", rft_path("wt.zarr"),
           (size_t)4 * NX * NY * 2);
  bf_refused(rft_path("wt.zarr"), NULL, RF_ECORRUPT, line);
  rf_volume_slabs *sl = NULL;
  char err[1600] = "";
  uint8_t *planes = malloc((size_t)NX * NY * 2 * 9);
  assert_int_equal(rf_volume_slabs_open(rft_path("wt.zarr"), NULL, &sl, err, sizeof err), RF_OK);
  assert_int_equal(rf_volume_slabs_read(sl, 8, planes, err, sizeof err), RF_OK);
  assert_memory_equal(planes, rf_volume_cdata(v), (size_t)NX * NY * 2 * 8);
  assert_int_equal(rf_volume_slabs_read(sl, 1, planes, err, sizeof err), RF_ECORRUPT);
  assert_string_equal(err, line);
  rf_volume_slabs_close(&sl);
  free(planes);
  rf_volume_close(&v);
}

static void test_refusals(void **state) {
  (void)state;
  rf_volume *v = bf_volume(8, 8, 8, RF_DTYPE_UINT16);
  char want[1600], p[1400];
  /* a missing chunk without a fill value (v2 null) */
  zspec s = {0, K_NONE, 0, {0, 1, 2, 3}, '.', 0, {4, 4, 4}, 2, "null", 0};
  write_zarr(rft_path("nf.zarr"), v, &s);
  snprintf(want, sizeof want, "%s: chunk 0.0.1 is missing and the array has no fill value", rft_path("nf.zarr"));
  bf_refused(rft_path("nf.zarr"), NULL, RF_ETRUNC, want);
  /* a truncated chunk, a corrupt one */
  zspec s2 = {1, K_ZSTD, 0, {0, 1, 2, 3}, '/', 0, {4, 4, 4}, 0, "0", 0};
  write_zarr(rft_path("c.zarr"), v, &s2);
  snprintf(p, sizeof p, "%s/c/1/0/1", rft_path("c.zarr"));
  size_t n = 0;
  uint8_t *b = rft_read_file(p, &n);
  rft_write(p, b, n - 3, NULL, 0);
  free(b);
  snprintf(want, sizeof want, "%s: chunk c/1/0/1: bad zstd data (want 128 bytes)", rft_path("c.zarr"));
  bf_refused(rft_path("c.zarr"), NULL, RF_ECORRUPT, want);
  /* codecs we do not support are named */
  meta_refused("crc.zarr", "zarr.json",
               V3_HEAD "[{\"name\": \"bytes\", \"configuration\": {\"endian\": \"little\"}}, {\"name\": \"crc32c\"}]}",
               RF_EFORMAT, "unsupported codec 'crc32c'");
  meta_refused("sh.zarr", "zarr.json",
               V3_HEAD "[{\"name\": \"sharding_indexed\", \"configuration\": {\"chunk_shape\": [4, 4, 4]}}]}",
               RF_EFORMAT, "unsupported codec 'sharding_indexed'");
  meta_refused("lz.zarr", ".zarray",
               "{\"zarr_format\": 2, \"shape\": [8, 8, 8], \"chunks\": [8, 8, 8], \"dtype\": \"<u2\","
               " \"compressor\": {\"id\": \"lzma\"}, \"fill_value\": 0, \"order\": \"C\", \"filters\": null}",
               RF_EFORMAT, "unsupported compressor 'lzma'");
  meta_refused("lz.zarr", ".zarray",
               "{\"zarr_format\": 2, \"shape\": [8, 8, 8], \"chunks\": [8, 8, 8], \"dtype\": \"<c16\","
               " \"compressor\": null, \"fill_value\": 0, \"order\": \"C\", \"filters\": null}",
               RF_EDTYPE, "unsupported dtype '<c16'");
  meta_refused("lz.zarr", ".zarray",
               "{\"zarr_format\": 2, \"shape\": [8, 8], \"chunks\": [8, 8], \"dtype\": \"<u2\","
               " \"compressor\": null, \"fill_value\": 0, \"order\": \"C\", \"filters\": null}",
               RF_EFORMAT, "shape must list 3 to 5 sizes (z, y, x last)");
  rft_write(rft_path("lz.zarr/.zarray"), "{\"zarr_format\": ", 16, NULL, 0);
  rf_volume *g = NULL;
  char err[1024];
  assert_int_equal(rf_volume_read(rft_path("lz.zarr"), NULL, &g, err, sizeof err), RF_EFORMAT);
  assert_non_null(strstr(err, "lz.zarr/.zarray: bad JSON at line 1: "));
  /* a FIFO as a chunk */
  rft_remove_all(rft_path("c.zarr"));
  write_zarr(rft_path("c.zarr"), v, &s2);
  snprintf(p, sizeof p, "%s/c/0/0/0", rft_path("c.zarr"));
  unlink(p);
  assert_int_equal(mkfifo(p, 0600), 0);
  snprintf(want, sizeof want, "%s: chunk c/0/0/0 cannot be read", rft_path("c.zarr"));
  bf_refused(rft_path("c.zarr"), NULL, RF_EIO, want);
  /* mutations of a metadata file */
  rft_remove_all(rft_path("c.zarr"));
  write_zarr(rft_path("c.zarr"), v, &s2);
  b = rft_read_file(rft_path("c.zarr/zarr.json"), &n);
  unsigned char *mut = malloc(n);
  uint64_t seed = 42;
  for (int r = 0; r < 300; r++) {
    memcpy(mut, b, n);
    seed = seed * 6364136223846793005ull + 1442695040888963407ull;
    mut[(seed >> 33) % n] = (unsigned char)(seed >> 20);
    rft_write(rft_path("c.zarr/zarr.json"), mut, n, NULL, 0);
    rf_status st = rf_volume_read(rft_path("c.zarr"), NULL, &g, err, sizeof err);
    if (st == RF_OK) rf_volume_close(&g);
    else assert_null(strchr(err, '\n'));
  }
  free(mut), free(b);
  rf_volume_close(&v);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_v2_v3_codecs),
      cmocka_unit_test(test_fill_and_render),
      cmocka_unit_test(test_ome),
      cmocka_unit_test(test_time_channel),
      cmocka_unit_test(test_whole_plane_chunks),
      cmocka_unit_test(test_refusals),
  };
  return cmocka_run_group_tests(tests, rft_setup, rft_teardown);
}
