rf_src += files('rfb.c', 'reader.c', 'stream.c', 'decode.c', 'raw.c', 'nrrd.c', 'nifti.c',
  'metaimage.c', 'slabs.c', 'paths.c', 'tiff.c', 'hdf5.c', 'zarr.c')
