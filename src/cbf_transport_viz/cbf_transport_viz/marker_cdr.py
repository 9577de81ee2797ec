"""``markers.Marker`` lists -> the wire bytes of a ``visualization_msgs/MarkerArray`` (no rclpy).

The bytes rclpy's ``serialize_message`` gives for the same MarkerArray (plain CDR, little endian,
the layout described in ``cbf_transport_common/cdr.py``), written straight from the markers'
numpy arrays: about 20x cheaper than building the message objects and serialising them, so a
live visualiser can publish a scene every frame with ``publisher.publish(bytes)``. The fields a
marker of this project never uses are written empty: ``texture_resource``, ``texture``
(CompressedImage), ``uv_coordinates``, ``mesh_resource``, ``mesh_file``, and
``frame_locked``/``mesh_use_embedded_materials`` false.
"""

from __future__ import annotations

import struct

import numpy as np

from .markers import Marker

ENCAPSULATION = b'\x00\x01\x00\x00'
_NS = 1_000_000_000
_I = struct.Struct('<I')
_TIME = struct.Struct('<iI')            # builtin_interfaces/Time, Duration
_HEAD = struct.Struct('<iii')            # id, type, action
_POSE = struct.Struct('<10d')            # position, orientation (x y z w), scale
_COLOR_LIFE = struct.Struct('<4fiI?')    # color r g b a, lifetime sec nanosec, frame_locked


class _Writer:
    """A CDR body: primitives aligned to their size, counted from the end of the 4-byte
    encapsulation header."""

    __slots__ = ('buf', 'padding')

    def __init__(self):
        self.buf = bytearray(ENCAPSULATION)
        self.padding: list[tuple[int, int]] = []   # (offset in the bytes, length): zeros here

    def align(self, n: int) -> None:
        pad = -(len(self.buf) - 4) % n
        if pad:
            self.padding.append((len(self.buf), pad))
            self.buf += bytes(pad)

    def u32(self, v: int) -> None:
        self.align(4)
        self.buf += _I.pack(v)

    def string(self, s: str) -> None:
        b = s.encode()
        self.u32(len(b) + 1)
        self.buf += b + b'\x00'

    def packed(self, st: struct.Struct, align: int, *values) -> None:
        self.align(align)
        self.buf += st.pack(*values)

    def array(self, a: np.ndarray, align: int) -> None:
        """``a`` (already little endian, C order) as a sequence: count, then the elements."""
        self.u32(len(a))
        if len(a):
            self.align(align)
            self.buf += a.tobytes()


def _stamp(ns: int) -> tuple[int, int]:
    return int(ns // _NS), int(ns % _NS)


def _write_marker(w: _Writer, m: Marker) -> None:
    sec, nsec = _stamp(int(m.stamp_ns))
    w.packed(_TIME, 4, sec, nsec)
    w.string(m.frame_id)
    w.string(m.ns)
    w.packed(_HEAD, 4, int(m.id), int(m.type), int(m.action))
    p, o, s = m.position, m.orientation, m.scale
    w.packed(_POSE, 8, float(p[0]), float(p[1]), float(p[2]), float(o[0]), float(o[1]),
             float(o[2]), float(o[3]), float(s[0]), float(s[1]), float(s[2]))
    life = int(round(float(m.lifetime) * 1e9))
    c = m.color
    w.packed(_COLOR_LIFE, 4, float(c[0]), float(c[1]), float(c[2]), float(c[3]),
             life // _NS, life % _NS, False)
    w.array(np.ascontiguousarray(m.points, dtype='<f8').reshape(-1, 3), 8)
    w.array(np.ascontiguousarray(m.colors, dtype='<f4').reshape(-1, 4), 4)
    w.string('')                                  # texture_resource
    w.packed(_TIME, 4, 0, 0)                      # texture: CompressedImage header stamp,
    w.string('')                                  #   frame_id,
    w.string('')                                  #   format,
    w.u32(0)                                      #   data
    w.u32(0)                                      # uv_coordinates
    w.string(m.text)
    w.string('')                                  # mesh_resource
    w.string('')                                  # mesh_file.filename
    w.u32(0)                                      # mesh_file.data
    w.buf += b'\x00'                              # mesh_use_embedded_materials


def encode(markers: list[Marker]) -> _Writer:
    """The writer holding the MarkerArray of ``markers``: ``.buf`` the bytes, ``.padding`` where
    CDR leaves bytes unspecified (zeros here; rclpy leaves whatever was in its buffer)."""
    w = _Writer()
    w.u32(len(markers))
    for m in markers:
        _write_marker(w, m)
    return w


def marker_array_bytes(markers: list[Marker]) -> bytes:
    """The serialised ``visualization_msgs/MarkerArray`` of ``markers`` (wire bytes)."""
    return bytes(encode(markers).buf)
