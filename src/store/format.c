/* The .rfb byte layout: encoding and decoding of the header and the index
 * entries (little-endian, fixed offsets, see docs/brick-store.md), the CRC-32
 * that covers every byte, and the conversion of cells between floats and the
 * volume's native type. Nothing here does I/O or validates meaning; the
 * reader (store.c) decides what a decoded field may hold.
 */
#include <math.h>
#include <string.h>
#include <zlib.h>

#include "store/store_internal.h"

/* n bytes little-endian (n <= 8). */
static void put_le(uint8_t *p, uint64_t v, int n) {
  for (int i = 0; i < n; i++) p[i] = (uint8_t)(v >> (8 * i));
}

static uint64_t get_le(const uint8_t *p, int n) {
  uint64_t v = 0;
  for (int i = 0; i < n; i++) v |= (uint64_t)p[i] << (8 * i);
  return v;
}

static void put32(uint8_t *p, uint32_t v) { put_le(p, v, 4); }
static void put64(uint8_t *p, uint64_t v) { put_le(p, v, 8); }
static uint32_t get32(const uint8_t *p) { return (uint32_t)get_le(p, 4); }
static uint64_t get64(const uint8_t *p) { return get_le(p, 8); }

/* name(x): the bits of x, of type From, as a To of the same size. */
#define BIT_CAST(name, To, From)                                      \
  static To name(From x) {                                            \
    To y;                                                             \
    _Static_assert(sizeof(To) == sizeof(From), #name ": sizes differ"); \
    memcpy(&y, &x, sizeof y);                                         \
    return y;                                                         \
  }
BIT_CAST(bits_of_double, uint64_t, double)
BIT_CAST(double_of_bits, double, uint64_t)
BIT_CAST(bits_of_float, uint32_t, float)
BIT_CAST(float_of_bits, float, uint32_t)
#undef BIT_CAST

int rf__store_same_float(float a, float b) { return bits_of_float(a) == bits_of_float(b); }

uint32_t rf__store_crc(const void *p, size_t n) {
  const uint8_t *b = p;
  uLong crc = crc32(0L, Z_NULL, 0);
  while (n > 0) { /* zlib takes uInt lengths */
    uInt chunk = n > (1u << 30) ? (1u << 30) : (uInt)n;
    crc = crc32(crc, b, chunk);
    b += chunk;
    n -= chunk;
  }
  return (uint32_t)crc;
}

uint32_t rf__store_crc_combine(uint32_t crc_a, uint32_t crc_b, uint64_t len_b) {
  return (uint32_t)crc32_combine(crc_a, crc_b, (z_off_t)len_b);
}

void rf__store_header_encode(const rf__store_header *h, uint8_t out[RF__STORE_HEADER_SIZE]) {
  memset(out, 0, RF__STORE_HEADER_SIZE);
  memcpy(out, RF__STORE_MAGIC, RF__STORE_MAGIC_LEN);
  put32(out + 8, h->version);
  put32(out + 12, h->header_size);
  put32(out + 16, h->dtype);
  put32(out + 20, h->cell);
  put32(out + 24, h->ghost);
  put32(out + 28, h->compression);
  put32(out + 32, (uint32_t)h->level);
  for (int a = 0; a < 3; a++) {
    put32(out + 36 + 4 * a, h->ncells[a]);
    put64(out + 48 + 8 * a, (uint64_t)h->dims[a]);
    put64(out + 72 + 8 * a, bits_of_double(h->spacing[a]));
  }
  put64(out + 96, h->cells_total);
  put64(out + 104, h->index_offset);
  put64(out + 112, h->file_size);
  put32(out + 120, h->levels);
  put32(out + RF__STORE_HEADER_CRC_AT, rf__store_crc(out, RF__STORE_HEADER_CRC_AT));
}

void rf__store_header_decode(const uint8_t in[RF__STORE_HEADER_SIZE], rf__store_header *h) {
  h->version = get32(in + 8);
  h->header_size = get32(in + 12);
  h->dtype = get32(in + 16);
  h->cell = get32(in + 20);
  h->ghost = get32(in + 24);
  h->compression = get32(in + 28);
  h->level = (int32_t)get32(in + 32);
  for (int a = 0; a < 3; a++) {
    h->ncells[a] = get32(in + 36 + 4 * a);
    h->dims[a] = (int64_t)get64(in + 48 + 8 * a);
    h->spacing[a] = double_of_bits(get64(in + 72 + 8 * a));
  }
  h->cells_total = get64(in + 96);
  h->index_offset = get64(in + 104);
  h->file_size = get64(in + 112);
  h->levels = get32(in + 120);
}

void rf__store_entry_encode(const rf__store_entry *e, uint8_t out[RF__STORE_ENTRY_SIZE]) {
  put64(out, e->offset);
  put64(out + 8, e->csize);
  put64(out + 16, e->rsize);
  put32(out + 24, bits_of_float(e->lo));
  put32(out + 28, bits_of_float(e->hi));
  put32(out + 32, e->crc);
  put32(out + 36, e->flags);
}

void rf__store_entry_decode(const uint8_t in[RF__STORE_ENTRY_SIZE], rf__store_entry *e) {
  e->offset = get64(in);
  e->csize = get64(in + 8);
  e->rsize = get64(in + 16);
  e->lo = float_of_bits(get32(in + 24));
  e->hi = float_of_bits(get32(in + 28));
  e->crc = get32(in + 32);
  e->flags = get32(in + 36);
}

void rf__store_to_native(rf_dtype t, const float *src, size_t n, uint8_t *dst) {
  size_t i;
  switch (t) {
    case RF_DTYPE_UINT8:
      for (i = 0; i < n; i++) dst[i] = (uint8_t)src[i];
      break;
    case RF_DTYPE_UINT16:
      for (i = 0; i < n; i++) {
        uint16_t v = (uint16_t)src[i];
        dst[2 * i] = (uint8_t)v;
        dst[2 * i + 1] = (uint8_t)(v >> 8);
      }
      break;
    case RF_DTYPE_INT16:
      for (i = 0; i < n; i++) {
        uint16_t v = (uint16_t)(int16_t)src[i];
        dst[2 * i] = (uint8_t)v;
        dst[2 * i + 1] = (uint8_t)(v >> 8);
      }
      break;
    case RF_DTYPE_FLOAT32:
      for (i = 0; i < n; i++) put32(dst + 4 * i, bits_of_float(src[i]));
      break;
  }
}

void rf__store_from_native(rf_dtype t, const uint8_t *src, size_t n, float *dst) {
  size_t i;
  switch (t) {
    case RF_DTYPE_UINT8:
      for (i = 0; i < n; i++) dst[i] = (float)src[i];
      break;
    case RF_DTYPE_UINT16:
      for (i = 0; i < n; i++) dst[i] = (float)(uint16_t)(src[2 * i] | (src[2 * i + 1] << 8));
      break;
    case RF_DTYPE_INT16:
      for (i = 0; i < n; i++)
        dst[i] = (float)(int16_t)(uint16_t)(src[2 * i] | (src[2 * i + 1] << 8));
      break;
    case RF_DTYPE_FLOAT32:
      for (i = 0; i < n; i++) dst[i] = float_of_bits(get32(src + 4 * i));
      break;
  }
}

/* Integer cells: min/max on the integers (a loop compilers vectorise), then
 * converted; exact, since every value converts exactly and conversion is
 * monotone. Float cells: rf_values_minmax's own rule (NaNs ignored, none
 * left gives 0, 0), so the result is bit-identical to it on the floats. */
#define RF__INT_MINMAX(T, GET)                         \
  do {                                                 \
    T a = GET(0), b = GET(0);                          \
    for (size_t i = 1; i < n; i++) {                   \
      T v = GET(i);                                    \
      a = v < a ? v : a;                               \
      b = v > b ? v : b;                               \
    }                                                  \
    *lo = (float)a;                                    \
    *hi = (float)b;                                    \
  } while (0)

#define RF__U8(i) (src[i])
#define RF__U16(i) ((uint16_t)(src[2 * (i)] | (src[2 * (i) + 1] << 8)))
#define RF__I16(i) ((int16_t)RF__U16(i))

static void float_minmax(const uint8_t *src, size_t n, float *lo, float *hi) {
  float a = INFINITY, b = -INFINITY;
  for (size_t i = 0; i < n; i++) {
    float v = float_of_bits(get32(src + 4 * i));
    if (v < a) a = v;
    if (v > b) b = v;
  }
  if (a > b) a = b = 0.0f;
  *lo = a;
  *hi = b;
}

void rf__store_native_minmax(rf_dtype t, const uint8_t *src, size_t n, float *lo, float *hi) {
  *lo = *hi = 0.0f;
  if (n == 0) return;
  switch (t) {
    case RF_DTYPE_UINT8: RF__INT_MINMAX(uint8_t, RF__U8); break;
    case RF_DTYPE_UINT16: RF__INT_MINMAX(uint16_t, RF__U16); break;
    case RF_DTYPE_INT16: RF__INT_MINMAX(int16_t, RF__I16); break;
    case RF_DTYPE_FLOAT32: float_minmax(src, n, lo, hi); break;
  }
}
