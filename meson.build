project('wavetensor', 'c', 'cython',
  version: run_command('python3', 'tools/print_version.py', check: true).stdout().strip(),
  meson_version: '>=1.2',
  default_options: ['buildtype=release', 'c_std=c11', 'b_ndebug=if-release'])

py = import('python').find_installation(pure: false)
cc = meson.get_compiler('c')
m_dep = cc.find_library('m', required: false)
# OpenMP parallelises tensor emission, sorting and relighting; without it the kernels run
# serially (the README says to install a compiler with OpenMP).
omp_dep = dependency('openmp', required: false)
# Only the flags this compiler understands (MSVC and clang differ from gcc).
kernel_args = cc.get_supported_arguments(['-O3', '-fno-math-errno'])

inc = include_directories('csrc')
# The C kernels are compiled once into a static library that each extension links.
wtcore = static_library('wtcore',
  ['csrc/wt_dwt.c', 'csrc/wt_interval.c', 'csrc/wt_binding.c', 'csrc/wt_sort.c', 'csrc/wt_runs.c',
   'csrc/wt_relight.c', 'csrc/wt_threads.c', 'csrc/wt_view.c', 'csrc/wt_fixed.c',
   'csrc/wt_held.c'],
  include_directories: inc,
  c_args: kernel_args,
  dependencies: [m_dep, omp_dep],
  pic: true)

subdir('wavetensor')
