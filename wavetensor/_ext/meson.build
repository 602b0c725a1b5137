# Cython bindings of the C kernels: one extension per area, all linked with the static
# library wtcore (built once in the top-level meson.build).
cython_args = ['-X', 'language_level=3', '-X', 'boundscheck=False', '-X', 'wraparound=False']

foreach ext : ['_status', '_transform_ext', '_binding_ext', '_relight_ext', '_fixed_ext']
  py.extension_module(ext, ext + '.pyx',
    include_directories: inc,
    link_with: wtcore,
    dependencies: [m_dep, omp_dep],
    cython_args: cython_args,
    install: true,
    subdir: 'wavetensor/_ext')
endforeach

py.install_sources(['__init__.py', '_ckernels.pxd', '_status.pxd'], subdir: 'wavetensor/_ext')
