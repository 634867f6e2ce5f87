rf_src += files('rfb.c', 'reader.c', 'stream.c', 'decode.c', 'raw.c', 'nrrd.c', 'nifti.c',
  'metaimage.c', 'slabs.c', 'identity.c', 'paths.c', 'tiff.c', 'hdf5.c', 'zarr.c', 'dicom.c')
# The GDCM shim (C++) is not in the library: it is the module
# librayfront-dicom.so (meson.build), loaded by dicom.c on first use.
