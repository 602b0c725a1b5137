"""Numbers the relighting application uses in several places, named once."""

#: Array elements one working chunk may hold (32 MiB of float64): bounds the temporary memory
#: of transport, pixel sums and coefficient encoding whatever the vertex count.
CHUNK_ELEMENTS = 1 << 22
#: Vertices per precomputation chunk (ray casting, transport, encoding).
VERTEX_CHUNK = 1024
#: Degrees the lighting turns between timed frames (each frame sees a new lighting).
FRAME_ROTATION_DEG = 20.0
#: (width, height) of rendered views.
IMAGE_SIZE = (480, 360)
#: Default wavelets on each cube face: boundary-adapted (docs/design.md §2.1).  Smooth maps are not
#: periodic across a face, so periodized smooth wavelets pay for a jump at every face edge
#: (sky at n = 32, 16/64/128 lighting coefficients: D6 periodized 0.217/0.091/0.056, D6 on
#: the interval 0.083/0.017/0.015, Haar 0.111/0.024/0.020; docs/interval.md).  Haar is the
#: same basis either way.
DEFAULT_BOUNDARY = "interval"
#: Most frames a job times per configuration (relight, demo, bench): a bound, so that a typing
#: slip (``--frames 99999999999999999999``) is refused instead of running for ever.
MAX_FRAMES = 1000
#: Largest resolution of the built-in knot scene (2048: about 12.6 million vertices).
MAX_KNOT_SIZE = 2048
#: Most levels of 4:1 triangle subdivision (``subdivide``, ``--subdivide``): 4^12 = 16.8 million
#: triangles per input triangle, beyond any mesh the 50-million-face limit lets through.
MAX_SUBDIVIDE = 12
