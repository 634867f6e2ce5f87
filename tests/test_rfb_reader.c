/* A brick store is accepted wherever a volume is: rf_volume_read on a .rfb
 * gives back exactly the voxels the store was built from, for every dtype
 * and for cells that do not divide the volume; a damaged store is refused. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>
#include <stdio.h>
#include <unistd.h>

#include "rayfront/store.h"
#include "rf_test_util.h"
#include "slabs_check.h"

static void roundtrip(rf_dtype t, int cell) {
  char dir[] = "/tmp/rf-rfb-XXXXXX", path[64], err[256] = "";
  assert_non_null(mkdtemp(dir));
  snprintf(path, sizeof path, "%s/v.rfb", dir);
  rf_volume *v = rft_volume(19, 14, 23, t, 0.8);
  rf_store_writer_settings ws;
  rf_store_writer_settings_default(&ws);
  ws.cell = cell;
  assert_int_equal(rf_store_write_volume(path, v, &ws, err, sizeof err), RF_OK);
  rf_volume *back = NULL;
  assert_int_equal(rf_volume_read(path, NULL, &back, err, sizeof err), RF_OK);
  const rf_volume_info *a = rf_volume_get_info(v), *b = rf_volume_get_info(back);
  assert_int_equal(a->dtype, b->dtype);
  for (int i = 0; i < 3; i++) {
    assert_int_equal(a->dims[i], b->dims[i]);
    assert_true(a->spacing[i] == b->spacing[i]);
  }
  size_t n = (size_t)a->dims[0] * (size_t)a->dims[1] * (size_t)a->dims[2] * rf_dtype_size(a->dtype);
  assert_memory_equal(rf_volume_cdata(v), rf_volume_cdata(back), n);
  sc_check(path, NULL, back, RF_OK); /* .rfb: read whole, then sliced */
  /* One flipped byte near the end (a cell frame): refused, naming the cell. */
  FILE *f = fopen(path, "r+b");
  assert_non_null(f);
  fseek(f, -3, SEEK_END);
  int ch = fgetc(f);
  fseek(f, -3, SEEK_END);
  fputc(ch ^ 0x20, f);
  fclose(f);
  rf_volume *bad = NULL;
  assert_int_equal(rf_volume_read(path, NULL, &bad, err, sizeof err), RF_ECORRUPT);
  assert_null(bad);
  assert_non_null(strstr(err, "cell"));
  sc_check(path, NULL, NULL, RF_ECORRUPT);
  rf_volume_close(&v);
  rf_volume_close(&back);
  unlink(path);
  rmdir(dir);
}

static void test_rfb_roundtrip(void **state) {
  (void)state;
  const rf_dtype types[] = {RF_DTYPE_UINT8, RF_DTYPE_UINT16, RF_DTYPE_INT16, RF_DTYPE_FLOAT32};
  for (int i = 0; i < 4; i++) {
    roundtrip(types[i], 4);
    roundtrip(types[i], 8 + 3 * i);
  }
}

int main(void) {
  const struct CMUnitTest tests[] = {cmocka_unit_test(test_rfb_roundtrip)};
  return cmocka_run_group_tests(tests, NULL, NULL);
}
