/* Fuzz target for one volume reader, through the public rf_volume_read on a
 * file named FUZZ_FILE (set per target in meson.build: "in.nii" for NIfTI-1,
 * "in.mha" for MetaImage, "in.tif" for TIFF, "in.h5" for HDF5; a detached
 * part, ElementDataFile or a .hdr's .img, resolves inside the scratch
 * directory). A volume read must be
 * consistent; a failure leaves no volume and says why in one line. */
#include "fuzz_util.h"

#include "rayfront/rayfront.h"

#ifndef FUZZ_FILE
#error "FUZZ_FILE names the input file (meson.build)"
#endif

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
  fuzz_read_volume(fuzz_write(FUZZ_FILE, data, size), NULL);
  return 0;
}
