"""A fast CDR codec for the graph's messages: the exact bytes rclpy would put on the wire.

ROS 2 over Fast DDS serialises a message as plain CDR, little endian (XCDR1): a 4-byte
encapsulation header ``00 01 00 00``, then every field in declaration order, each primitive
aligned to its own size (1, 2, 4 or 8 bytes) counted from the end of that header; a string is a
``uint32`` length that includes its terminating NUL, the bytes and the NUL; a sequence is a
``uint32`` count and its elements; a nested message has no alignment of its own.

Once the strings and sequence lengths of a message are fixed (the graph's messages always carry
``frame_id`` "world" and one element per UAV), its byte layout is fixed too. :class:`Layout`
compiles such a shape into ``struct`` formats once; :class:`Codec` then packs a flat list of the
message's values (every leaf field in declaration order, sequences element by element, strings
and lengths left out) into bytes, and unpacks bytes into that list, in a few microseconds instead
of building and walking Python message objects. A message of another shape (another frame_id,
another number of elements) is read by a general walker and decoded all the same.

No rclpy: the message classes are only read for their field lists.
"""

from __future__ import annotations

import importlib
import struct
from dataclasses import dataclass

ENCAPSULATION = b'\x00\x01\x00\x00'   # CDR, little endian, no options
_PRIM = {'boolean': '?', 'octet': 'B', 'byte': 'B', 'char': 'B', 'uint8': 'B', 'int8': 'b',
         'uint16': 'H', 'int16': 'h', 'uint32': 'I', 'int32': 'i', 'uint64': 'Q', 'int64': 'q',
         'float': 'f', 'double': 'd'}


class LayoutMismatch(ValueError):
    """The bytes do not have the shape (string contents, sequence lengths) of this layout."""


def message_class(type_name: str):
    """``pkg/Name`` or ``pkg/msg/Name`` -> the generated message class."""
    parts = type_name.split('/')
    pkg, name = parts[0], parts[-1]
    return getattr(importlib.import_module(f'{pkg}.msg'), name)


def _fields(cls) -> list[tuple[str, str]]:
    return list(cls.get_fields_and_field_types().items())


@dataclass(frozen=True)
class _Const:
    offset: int
    data: bytes


class Layout:
    """The byte layout of ``cls`` with the given ``strings`` (dotted path -> str) and sequence
    ``sizes`` (dotted path -> length); paths inside a sequence of messages use the sequence's
    own path (``uavs``), not an element's, so every element shares them."""

    def __init__(self, cls, sizes: dict[str, int] | None = None, strings: dict[str, str] | None = None):
        self.cls = cls
        self.sizes = dict(sizes or {})
        self.strings = dict(strings or {})
        self.fmt: list[str] = []         # format of the current data segment
        self._segments: list[tuple[int, str, int]] = []    # (offset, format, number of values)
        self._seg_start = 0
        self._nvals = 0
        self._consts: list[_Const] = []
        self.names: list[str] = []
        self.padding: list[tuple[int, int]] = []   # (offset, length): bytes CDR leaves unspecified
        self.offset = 0
        self._walk(cls, '', '')
        self._close_segment()
        self.size = self.offset
        template = bytearray(self.size)
        for c in self._consts:
            template[c.offset:c.offset + len(c.data)] = c.data
        self.template = bytes(template)
        self.structs = [(off, struct.Struct('<' + fmt), n) for off, fmt, n in self._segments]
        self.count = self._nvals

    # -- compilation ---------------------------------------------------------------------------
    def _align(self, n: int) -> None:
        pad = -self.offset % n
        if pad:
            self.fmt.append(f'{pad}x')
            self.padding.append((self.offset, pad))
            self.offset += pad

    def _close_segment(self) -> None:
        if self.fmt:
            self._segments.append((self._seg_start, ''.join(self.fmt), self._nvals_seg))
        self.fmt = []
        self._nvals_seg = 0
        self._seg_start = self.offset

    def _prim(self, ch: str, name: str) -> None:
        if not self.fmt:
            self._seg_start = self.offset
            self._nvals_seg = 0
        n = struct.calcsize(ch)
        self._align(n)
        self.fmt.append(ch)
        self.offset += n
        self._nvals_seg += 1
        self._nvals += 1
        self.names.append(name)

    def _const(self, data: bytes, align: int) -> None:
        # padding before a constant belongs to the constant (zeros in the template)
        self._close_segment()
        pad = -self.offset % align
        if pad:
            self.padding.append((self.offset, pad))
        self.offset += pad
        self._consts.append(_Const(self.offset, data))
        self.offset += len(data)
        self._seg_start = self.offset

    def _walk(self, cls, path: str, key: str) -> None:
        for name, typ in _fields(cls):
            p = f'{path}.{name}' if path else name
            k = f'{key}.{name}' if key else name
            self._field(typ, p, k)

    def _field(self, typ: str, path: str, key: str) -> None:
        if typ in _PRIM:
            self._prim(_PRIM[typ], path)
        elif typ == 'string' or typ.startswith('string<'):
            s = self.strings.get(key, '').encode() + b'\x00'
            self._const(struct.pack('<I', len(s)) + s, 4)
        elif typ.startswith('sequence<'):
            inner = typ[len('sequence<'):-1].split(',')[0].strip()
            n = self.sizes.get(key, 0)
            self._const(struct.pack('<I', n), 4)
            for j in range(n):
                self._field(inner, f'{path}[{j}]', key)
        elif '[' in typ and typ.endswith(']'):
            inner, n = typ[:-1].split('[')
            for j in range(int(n)):
                self._field(inner, f'{path}[{j}]', key)
        else:
            self._walk(message_class(typ), path, key)

    # -- use -------------------------------------------------------------------------------------
    def pack(self, values) -> bytes:
        """``values`` (``count`` leaf values in declaration order) -> the message's wire bytes."""
        buf = bytearray(self.template)
        k = 0
        for off, st, n in self.structs:
            st.pack_into(buf, off, *values[k:k + n])
            k += n
        return ENCAPSULATION + bytes(buf)

    def without_padding(self, data: bytes) -> bytes:
        """``data`` with its padding bytes zeroed (serialisers may leave any value there)."""
        buf = bytearray(data)
        for off, n in self.padding:
            buf[4 + off:4 + off + n] = bytes(n)
        return bytes(buf[:4 + self.size])

    def matches(self, data: bytes) -> bool:
        """True when ``data`` has this layout's size, strings and sequence lengths."""
        if len(data) < self.size + 4 or data[:2] != ENCAPSULATION[:2]:
            return False
        body = memoryview(data)[4:]
        return all(body[c.offset:c.offset + len(c.data)] == c.data for c in self._consts)

    def unpack(self, data: bytes) -> tuple:
        """Wire bytes of this layout -> the leaf values (raises :class:`LayoutMismatch`)."""
        if not self.matches(data):
            raise LayoutMismatch(f'{self.cls.__name__}: bytes do not have the expected shape')
        out: tuple = ()
        for off, st, _ in self.structs:
            out += st.unpack_from(data, off + 4)
        return out


def _shape(cls, data: bytes) -> tuple[dict[str, int], dict[str, str]]:
    """Read the strings and sequence lengths of a serialised ``cls`` (a general, slower walk)."""
    sizes: dict[str, int] = {}
    strings: dict[str, str] = {}
    body = memoryview(data)[4:]
    off = 0

    def align(n):
        nonlocal off
        off += -off % n

    def field(typ, key):
        nonlocal off
        if typ in _PRIM:
            n = struct.calcsize(_PRIM[typ])
            align(n)
            off += n
        elif typ == 'string' or typ.startswith('string<'):
            align(4)
            (n,) = struct.unpack_from('<I', body, off)
            s = bytes(body[off + 4:off + 4 + n - 1]).decode()
            if strings.setdefault(key, s) != s:
                raise LayoutMismatch(f'{cls.__name__}: {key} differs between sequence elements')
            off += 4 + n
        elif typ.startswith('sequence<'):
            inner = typ[len('sequence<'):-1].split(',')[0].strip()
            align(4)
            (n,) = struct.unpack_from('<I', body, off)
            off += 4
            if sizes.setdefault(key, n) != n:
                raise LayoutMismatch(f'{cls.__name__}: {key} differs between sequence elements')
            for _ in range(n):
                field(inner, key)
        elif '[' in typ and typ.endswith(']'):
            inner, n = typ[:-1].split('[')
            for _ in range(int(n)):
                field(inner, key)
        else:
            walk(message_class(typ), key)

    def walk(c, key):
        for name, typ in _fields(c):
            field(typ, f'{key}.{name}' if key else name)

    try:
        walk(cls, '')
    except struct.error as exc:
        raise LayoutMismatch(f'{cls.__name__}: truncated message ({exc})') from None
    return sizes, strings


class Codec:
    """Pack and unpack one message type through cached :class:`Layout` s (see the module doc)."""

    def __init__(self, cls):
        self.cls = cls
        self._layouts: dict[tuple, Layout] = {}
        self._last: Layout | None = None

    def layout(self, sizes: dict[str, int] | None = None, strings: dict[str, str] | None = None) -> Layout:
        key = (tuple(sorted((sizes or {}).items())), tuple(sorted((strings or {}).items())))
        lay = self._layouts.get(key)
        if lay is None:
            lay = self._layouts[key] = Layout(self.cls, sizes, strings)
        return lay

    def pack(self, values, sizes: dict[str, int] | None = None, strings: dict[str, str] | None = None) -> bytes:
        return self.layout(sizes, strings).pack(values)

    def unpack(self, data: bytes) -> tuple[tuple, Layout]:
        """-> (leaf values, the layout they were read with: its ``sizes`` and ``strings``)."""
        lay = self._last
        if lay is None or not lay.matches(data):
            lay = self.layout(*_shape(self.cls, data))
            self._last = lay
        return lay.unpack(data), lay
