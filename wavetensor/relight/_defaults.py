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
