rf_src += files('rfb.c', 'reader.c', 'stream.c', 'decode.c', 'raw.c', 'nrrd.c', 'nifti.c',
  'metaimage.c', 'slabs.c', 'identity.c', 'paths.c', 'tiff.c', 'hdf5.c', 'zarr.c')
