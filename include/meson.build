if get_option('library')
  install_headers(
    'rayfront/rayfront.h', 'rayfront/export.h', 'rayfront/status.h', 'rayfront/volume.h',
    'rayfront/grid.h', 'rayfront/tf.h', 'rayfront/view.h', 'rayfront/image.h', 'rayfront/output.h',
    'rayfront/stats.h', 'rayfront/provider.h', 'rayfront/render.h', 'rayfront/gen.h',
    'rayfront/store.h', 'rayfront/renderer.h',
    subdir: 'rayfront')
endif
