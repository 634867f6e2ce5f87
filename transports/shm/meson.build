rf_src += files('shm.c', 'shm_source.c')
install_headers('rf_shm.h', subdir: 'rayfront')
