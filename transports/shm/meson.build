rf_src += files('shm.c', 'shm_source.c')
if get_option('library')
  install_headers('rf_shm.h', subdir: 'rayfront')
endif
