"""OpenMP runtime settings, made before any C extension (and so libgomp) is loaded.

The kernels run OpenMP parallel regions back to back on machines whose cores are shared with
other work: a background reader thread decoding and hashing store chunks, Dask workers, the
viewer's server.  libgomp's default wait policy lets the threads of a finished region spin
for a while before they sleep, which takes those cores from that other work.
``benchmarks/bench_wait_policy.py`` measures both policies in fresh processes (the table in
docs/scale.md): passive waiting shortens the streamed frame and its CPU seconds, and leaves
the tensor emission and the changing-view routes unchanged.

libgomp reads ``OMP_WAIT_POLICY`` once, when it is loaded: a value the user set (in the
environment, or in ``os.environ`` before importing wavetensor) is kept; a libgomp loaded
earlier by another package keeps whatever it read then.
"""
import os

#: the wait policy set when the environment names none
DEFAULT_WAIT_POLICY = "PASSIVE"

os.environ.setdefault("OMP_WAIT_POLICY", DEFAULT_WAIT_POLICY)
