# The out-of-core disk provider over a brick store (rf_disk.h).
rf_src += files('disk_provider.c', 'disk_source.c')
if get_option('library')
  install_headers('rf_disk.h', subdir: 'rayfront')
endif
