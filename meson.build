project('wavetensor', 'c', 'cython',
  version: '0.1.0',
  meson_version: '>=1.2',
  default_options: ['buildtype=release', 'c_std=c11', 'b_ndebug=if-release'])

py = import('python').find_installation(pure: false)
cc = meson.get_compiler('c')
m_dep = cc.find_library('m', required: false)
# OpenMP parallelises tensor emission and sorting; without it the kernels run serially.
omp_dep = dependency('openmp', required: false)

# The C kernels are compiled once into a static library that each extension links.
wtcore = static_library('wtcore',
  ['csrc/wt_dwt.c', 'csrc/wt_interval.c', 'csrc/wt_binding.c', 'csrc/wt_sort.c',
   'csrc/wt_relight.c'],
  include_directories: include_directories('csrc'),
  c_args: ['-O3', '-fno-math-errno'],
  dependencies: [m_dep, omp_dep],
  pic: true)

subdir('wavetensor')
