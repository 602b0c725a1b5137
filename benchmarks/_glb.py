"""A minimal glTF 2.0 binary (GLB) writer for an unlit mesh with per-vertex colours.

The viewer shows radiance that was already computed per vertex, so the browser must not light
the mesh again: the material is ``KHR_materials_unlit`` (three.js's ``GLTFLoader`` turns it into
a ``MeshBasicMaterial``) and the colour is the vertex attribute ``COLOR_0`` (normalised
unsigned bytes, RGBA).  Positions and indices are packed once (:class:`GlbMesh`); a new frame
only replaces the colour bytes, so building a frame's payload is a copy, not an export.
"""
from __future__ import annotations

import json
import struct

import numpy as np

__all__ = ["GlbMesh"]

_ARRAY_BUFFER, _ELEMENT_ARRAY_BUFFER = 34962, 34963
_FLOAT, _UBYTE, _UINT = 5126, 5121, 5125


def _pad4(b, fill=b"\x00"):
    return b + fill * (-len(b) % 4)


class GlbMesh:
    """Triangle mesh packed for GLB payloads whose vertex colours change.

    Parameters
    ----------
    vertices : (P, 3) array_like
        Positions.
    faces : (F, 3) array_like of int
        Triangles (indices into ``vertices``).

    Examples
    --------
    >>> import numpy as np
    >>> m = GlbMesh(np.eye(3), [[0, 1, 2]])
    >>> glb = m.payload(np.full((3, 3), 255, np.uint8))
    >>> glb[:4], len(glb) % 4
    (b'glTF', 0)
    """

    def __init__(self, vertices, faces):
        v = np.ascontiguousarray(vertices, dtype=np.float32)
        f = np.ascontiguousarray(faces, dtype=np.uint32)
        if v.ndim != 2 or v.shape[1] != 3 or not len(v):
            raise ValueError(f"vertices must be (P, 3) with P >= 1, got {v.shape}")
        if f.ndim != 2 or f.shape[1] != 3 or not len(f):
            raise ValueError(f"faces must be (F, 3) with F >= 1, got {f.shape}")
        if f.max() >= len(v):
            raise ValueError(f"faces index vertex {int(f.max())}, but there are {len(v)}")
        self.n_vertices = len(v)
        pos, idx = v.tobytes(), f.tobytes()
        self._head = pos + idx                      # 4-byte aligned: float32 and uint32
        ncol = 4 * self.n_vertices
        self._bin_len = len(self._head) + ncol
        gltf = {
            "asset": {"version": "2.0", "generator": "wavetensor viewer"},
            "extensionsUsed": ["KHR_materials_unlit"],
            "scene": 0, "scenes": [{"nodes": [0]}], "nodes": [{"mesh": 0}],
            "meshes": [{"primitives": [{"attributes": {"POSITION": 0, "COLOR_0": 2},
                                        "indices": 1, "material": 0}]}],
            "materials": [{"pbrMetallicRoughness": {"baseColorFactor": [1, 1, 1, 1],
                                                    "metallicFactor": 0, "roughnessFactor": 1},
                           "doubleSided": True, "extensions": {"KHR_materials_unlit": {}}}],
            "buffers": [{"byteLength": self._bin_len}],
            "bufferViews": [
                {"buffer": 0, "byteOffset": 0, "byteLength": len(pos), "target": _ARRAY_BUFFER},
                {"buffer": 0, "byteOffset": len(pos), "byteLength": len(idx),
                 "target": _ELEMENT_ARRAY_BUFFER},
                {"buffer": 0, "byteOffset": len(self._head), "byteLength": ncol,
                 "target": _ARRAY_BUFFER}],
            "accessors": [
                {"bufferView": 0, "componentType": _FLOAT, "count": self.n_vertices,
                 "type": "VEC3", "min": v.min(axis=0).tolist(), "max": v.max(axis=0).tolist()},
                {"bufferView": 1, "componentType": _UINT, "count": int(f.size), "type": "SCALAR"},
                {"bufferView": 2, "componentType": _UBYTE, "normalized": True,
                 "count": self.n_vertices, "type": "VEC4"}],
        }
        js = _pad4(json.dumps(gltf, separators=(",", ":")).encode(), b" ")
        total = 12 + 8 + len(js) + 8 + self._bin_len
        self._prefix = (struct.pack("<4sII", b"glTF", 2, total)
                        + struct.pack("<I4s", len(js), b"JSON") + js
                        + struct.pack("<I4s", self._bin_len, b"BIN\x00") + self._head)

    def payload(self, colours):
        """The GLB bytes with these vertex colours.

        Parameters
        ----------
        colours : (P, 3) or (P, 4) array of uint8
            Display colours (sRGB-encoded), one per vertex.

        Returns
        -------
        bytes
        """
        c = np.asarray(colours)
        if c.shape[0] != self.n_vertices or c.ndim != 2 or c.shape[1] not in (3, 4):
            raise ValueError(f"colours must be ({self.n_vertices}, 3 or 4), got {c.shape}")
        if c.dtype != np.uint8:
            raise TypeError(f"colours must be uint8 display values, got {c.dtype}")
        if c.shape[1] == 3:
            rgba = np.empty((self.n_vertices, 4), np.uint8)
            rgba[:, :3] = c
            rgba[:, 3] = 255
            c = rgba
        return self._prefix + np.ascontiguousarray(c).tobytes()
