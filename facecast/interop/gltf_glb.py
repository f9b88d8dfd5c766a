"""A binary glTF 2.0 container built from numpy arrays: the JSON chunk, the BIN chunk, and
the accessors, buffer views, images and animation parts that point into it."""

from __future__ import annotations

import json
import struct

import numpy as np

__all__ = ["ARRAY_BUFFER", "ELEMENT_ARRAY_BUFFER", "Glb"]

#: bufferView targets (the GPU buffer kind) of vertex attributes and of indices.
ARRAY_BUFFER = 34962
ELEMENT_ARRAY_BUFFER = 34963
#: The GLB header's magic ("glTF"), its version, and the chunk types JSON and BIN.
_MAGIC = 0x46546C67
_VERSION = 2
_JSON = 0x4E4F534A
_BIN = 0x004E4942
_COMPONENT = {np.dtype(np.float32): 5126, np.dtype(np.uint32): 5125,
              np.dtype(np.uint16): 5123, np.dtype(np.uint8): 5121}
_TYPES = {1: "SCALAR", 2: "VEC2", 3: "VEC3", 4: "VEC4"}


def _padded(data: bytes, fill: bytes) -> bytes:
    """Data padded to a multiple of 4 bytes (the GLB chunk alignment)."""
    return data + fill * (-len(data) % 4)


class Glb:
    """A glTF document being built: ``doc`` is its JSON, the binary data grows with each
    buffer view; ``to_bytes`` writes the .glb."""

    def __init__(self, generator: str) -> None:
        self.doc: dict = {"asset": {"version": "2.0", "generator": generator}}
        self._chunks: list[bytes] = []
        self._length = 0

    def _list(self, key: str) -> list:
        return self.doc.setdefault(key, [])

    def add(self, key: str, item: dict) -> int:
        """Append an item to a top-level array (nodes, meshes, ...); returns its index."""
        items = self._list(key)
        items.append(item)
        return len(items) - 1

    def view(self, data: bytes, target: int | None = None) -> int:
        """A buffer view holding ``data`` (4-byte aligned in the BIN chunk); returns its index."""
        view = {"buffer": 0, "byteOffset": self._length, "byteLength": len(data)}
        if target is not None:
            view["target"] = target
        self._chunks.append(_padded(data, b"\0"))
        self._length += len(self._chunks[-1])
        return self.add("bufferViews", view)

    def accessor(self, array: np.ndarray, *, target: int | None = None,
                 bounds: bool = False) -> int:
        """An accessor over a new buffer view of ``array`` (n or n x k, float32 or unsigned);
        ``bounds`` records min and max (required for positions and animation inputs)."""
        array = np.ascontiguousarray(array)
        width = 1 if array.ndim == 1 else array.shape[1]
        acc = {"bufferView": self.view(array.tobytes(), target),
               "componentType": _COMPONENT[array.dtype], "count": len(array),
               "type": _TYPES[width]}
        if bounds:
            acc.update(_bounds(array))
        return self.add("accessors", acc)

    def sparse_accessor(self, indices: np.ndarray, values: np.ndarray, count: int,
                        width: int, *, bounds: bool = False) -> int:
        """A float32 accessor of ``count`` items of ``width``, zero except the rows at
        ``indices`` (increasing), which hold ``values``; no buffer view for the zeros."""
        values = np.ascontiguousarray(values, dtype=np.float32).reshape(len(indices), width)
        acc: dict = {"componentType": 5126, "count": int(count), "type": _TYPES[width]}
        if len(indices):
            kind = np.uint16 if count <= 0xFFFF else np.uint32
            acc["sparse"] = {
                "count": len(indices),
                "indices": {"bufferView": self.view(np.asarray(indices, kind).tobytes()),
                            "componentType": _COMPONENT[np.dtype(kind)]},
                "values": {"bufferView": self.view(values.tobytes())}}
        if bounds:
            full = values if len(indices) == count else np.vstack([values,
                                                                   np.zeros((1, width))])
            acc.update(_bounds(full.astype(np.float32)))
        return self.add("accessors", acc)

    def image(self, data: bytes, mime: str, name: str) -> int:
        """An image stored in the BIN chunk; returns its index."""
        return self.add("images", {"bufferView": self.view(data), "mimeType": mime,
                                   "name": name})

    def to_bytes(self) -> bytes:
        """The .glb: header, JSON chunk (space-padded), BIN chunk (zero-padded)."""
        binary = b"".join(self._chunks)
        if binary:
            self.doc["buffers"] = [{"byteLength": len(binary)}]
        text = _padded(json.dumps(self.doc, separators=(",", ":"), allow_nan=False)
                       .encode("utf-8"), b" ")
        parts = [struct.pack("<II", len(text), _JSON), text]
        if binary:
            parts += [struct.pack("<II", len(binary), _BIN), binary]
        body = b"".join(parts)
        return struct.pack("<III", _MAGIC, _VERSION, 12 + len(body)) + body


def _bounds(array: np.ndarray) -> dict:
    """The min and max of each component, as JSON numbers (floats as float32 values)."""
    a = array.reshape(len(array), -1)
    if a.dtype.kind == "f":
        return {"min": [float(x) for x in a.min(axis=0)], "max": [float(x) for x in a.max(axis=0)]}
    return {"min": [int(x) for x in a.min(axis=0)], "max": [int(x) for x in a.max(axis=0)]}
