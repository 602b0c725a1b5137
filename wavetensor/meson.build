# The core (flat, as in PyWavelets), then the bindings, the application and the command line.
# tests/test_layout.py checks that every module in the tree is listed here.
py.install_sources(
  ['__init__.py', '_version.py', 'py.typed', '_atomic.py', '_config.py', '_openmp.py',
   '_validation.py', '_families.py', '_filter_data.py', '_transforms.py', '_interval.py',
   '_interval_tables.npz', '_interval_tables.json',
   '_connection.py', '_blocks.py', '_engine.py', '_interval_slide.py', '_tensor.py', '_cache.py', '_entry_check.py',
   '_database.py',
   '_quadrature.py',
   '_haar_triple.py', '_slice_plot.py'],
  subdir: 'wavetensor')

subdir('_ext')

py.install_sources(
  ['relight/__init__.py', 'relight/_adaptive.py', 'relight/_brdf.py', 'relight/_defaults.py', 'relight/_envmap.py',
   'relight/_inputs.py', 'relight/_metrics.py', 'relight/_outputs.py', 'relight/_pixel.py',
   'relight/_precompute.py', 'relight/_reference.py', 'relight/_relighter.py', 'relight/_split.py',
   'relight/_render.py',
   'relight/_run_bench.py', 'relight/_run_demo.py', 'relight/_run_relight.py',
   'relight/_run_store.py', 'relight/_scene.py', 'relight/_store.py', 'relight/_view.py',
   'relight/_visibility.py'],
  subdir: 'wavetensor/relight')

# Baselines beside the triple products (issue 22): double product, spherical harmonics,
# the stored-product pixel comparator.
py.install_sources(
  ['relight/baselines/__init__.py', 'relight/baselines/_bench.py', 'relight/baselines/_double.py',
   'relight/baselines/_gaunt.py',
   'relight/baselines/_pixel.py', 'relight/baselines/_products.py',
   'relight/baselines/_run.py', 'relight/baselines/_search.py',
   'relight/baselines/_sh.py'],
  subdir: 'wavetensor/relight/baselines')

# Light and camera changing every frame (issue 21): view-dependent BRDF tables and their routes.
py.install_sources(
  ['relight/dynamic/__init__.py', 'relight/dynamic/_relighter.py', 'relight/dynamic/_table.py',
   'relight/dynamic/_orbit.py', 'relight/dynamic/_run.py', 'relight/dynamic/_spec.py',
   'relight/dynamic/_table_cache.py', 'relight/dynamic/_truth.py'],
  subdir: 'wavetensor/relight/dynamic')

# The default materials' view-dependent BRDF tables (tools/build_brdf_tables.py; names carry
# their key's hash, so the folder is installed whole).
install_subdir('relight/data/tables',
  install_dir: py.get_install_dir() / 'wavetensor' / 'relight' / 'data')

# The interactive viewer (issue 23): a trame + trame-vtk page in the browser, the `view` extra.
py.install_sources(
  ['relight/viewer/__init__.py', 'relight/viewer/_browser.py',
   'relight/viewer/_model.py', 'relight/viewer/_frames.py', 'relight/viewer/_server.py'],
  subdir: 'wavetensor/relight/viewer')

# The real HDR maps shipped with the application, usable by name (CC0; licence beside them).
py.install_sources(
  ['relight/data/hdri/courtyard.exr', 'relight/data/hdri/forest.exr',
   'relight/data/hdri/interior.exr', 'relight/data/hdri/studio.exr',
   'relight/data/hdri/sunset.exr', 'relight/data/hdri/LICENSE.txt'],
  subdir: 'wavetensor/relight/data/hdri')

py.install_sources(
  ['cli/__init__.py', 'cli/__main__.py', 'cli/_common.py', 'cli/_scene_args.py', 'cli/_families.py',
   'cli/_build.py', 'cli/_tensor_args.py', 'cli/_cache.py', 'cli/_slice.py', 'cli/_relight.py',
   'cli/_relight_report.py', 'cli/_relight_checks.py', 'cli/_relight_dynamic.py',
   'cli/_build_tables.py',
   'cli/_demo.py', 'cli/_bench.py', 'cli/_precompute.py', 'cli/_store.py', 'cli/_view.py'],
  subdir: 'wavetensor/cli')

# The shipped read-only tensor database (docs/design.md §5), installed as wavetensor/tensors.
install_subdir('../tensors', install_dir: py.get_install_dir() / 'wavetensor')
