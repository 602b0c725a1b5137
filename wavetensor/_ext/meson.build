# Cython bindings of the C kernels: one extension per area, all linked with the static
# library wtcore (built once in the top-level meson.build).
cython_args = ['-X', 'language_level=3', '-X', 'boundscheck=False', '-X', 'wraparound=False']

foreach ext : ['_status', '_transform_ext', '_binding_ext', '_relight_ext']
  py.extension_module(ext, ext + '.pyx',
    include_directories: inc,
    link_with: wtcore,
    dependencies: [m_dep, omp_dep],
    cython_args: cython_args,
    install: true,
    subdir: 'wavetensor/_ext')
endforeach

# The fixed-width row kernels of the precomputation and its store (csrc/wt_fixed.c) are
# compiled into their own extension (they need nothing else of wtcore but the thread setting).
py.extension_module('_fixed_ext', ['_fixed_ext.pyx', '../../csrc/wt_fixed.c'],
  include_directories: inc,
  link_with: wtcore,
  c_args: kernel_args,
  dependencies: [m_dep, omp_dep],
  cython_args: cython_args,
  install: true,
  subdir: 'wavetensor/_ext')

py.install_sources(['__init__.py', '_ckernels.pxd', '_status.pxd'], subdir: 'wavetensor/_ext')
