inc = include_directories('../csrc')
cython_args = ['-X', 'language_level=3', '-X', 'boundscheck=False', '-X', 'wraparound=False']

foreach ext : ['_status', '_transform_ext', '_binding_ext', '_relight_ext']
  py.extension_module(ext, ext + '.pyx',
    include_directories: inc,
    link_with: wtcore,
    dependencies: [m_dep, omp_dep],
    cython_args: cython_args,
    install: true,
    subdir: 'wavetensor')
endforeach

py.install_sources(
  ['__init__.py', '__main__.py', '_version.py', '_families.py', '_filter_data.py',
   '_validation.py', '_transforms.py', '_cli.py', '_cmd_families.py',
   '_connection.py', '_blocks.py', '_engine.py', '_tensor.py', '_quadrature.py', '_config.py',
   '_envmap.py', '_scene.py', '_visibility.py', '_brdf.py', '_relight_pixel.py', '_metrics.py',
   '_render.py', '_relight.py', '_adaptive.py', '_interval.py',
   '_cache.py', '_cmd_build.py', '_cmd_cache.py', '_cmd_slice.py', '_slice_plot.py',
   '_haar_triple.py', '_relight_app.py', '_cmd_relight.py', '_cmd_demo.py', '_cmd_bench.py',
   '_ckernels.pxd', '_status.pxd'],
  subdir: 'wavetensor')

# The shipped read-only tensor database (SPEC §5), installed as wavetensor/tensors.
install_subdir('../tensors', install_dir: py.get_install_dir() / 'wavetensor')
