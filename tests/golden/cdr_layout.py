"""A reference XCDR1 (classic CDR, little endian) encoder for rclpy messages.

Used by make_golden.py to explain rclpy's bytes exactly: it encodes a message
from its rosidl introspection (`get_fields_and_field_types`) with zero padding
and records which byte offsets are alignment padding.

Why: rmw_fastrtps's `serialize_message` leaves alignment padding bytes
uninitialised (heap contents) and reports the *estimated* serialized size as
the length, so rclpy's output can end with a few unwritten bytes. Both are
legal CDR (a reader skips padding and stops at the end of the last field), but
they make a plain byte comparison with another encoder meaningless. With the
padding map, the Rust test compares every data byte exactly and every padding
byte only for being zero on the Rust side.

Rules (OMG CDR 1.x / XCDR1 as used by ROS 2): primitives aligned to their size
(max 8) relative to the first byte after the 4-byte encapsulation header;
string = uint32 length including the NUL, the UTF-8 bytes, NUL; sequence =
uint32 count then elements; fixed array = elements only; bool/octet/uint8 are
one byte.
"""

from __future__ import annotations

import importlib
import re
import struct

PRIMITIVES = {
    "boolean": ("<?", 1),
    "octet": ("<B", 1),
    "byte": ("<B", 1),
    "char": ("<B", 1),
    "uint8": ("<B", 1),
    "int8": ("<b", 1),
    "uint16": ("<H", 2),
    "int16": ("<h", 2),
    "uint32": ("<I", 4),
    "int32": ("<i", 4),
    "uint64": ("<Q", 8),
    "int64": ("<q", 8),
    "float": ("<f", 4),
    "double": ("<d", 8),
}

_SEQ = re.compile(r"^sequence<(.+?)(?:, *(\d+))?>$")
_ARR = re.compile(r"^(.+)\[(\d+)\]$")
_STR = re.compile(r"^string(?:<(\d+)>)?$")


class Encoder:
    """Accumulates CDR bytes (after the encapsulation header) and the padding offsets."""

    def __init__(self) -> None:
        self.buf = bytearray()
        self.padding: list[int] = []

    def align(self, n: int) -> None:
        while len(self.buf) % n:
            self.padding.append(len(self.buf))
            self.buf.append(0)

    def prim(self, kind: str, value) -> None:
        fmt, size = PRIMITIVES[kind]
        self.align(size)
        if kind in ("octet", "byte", "char") and isinstance(value, (bytes, bytearray)):
            value = value[0]
        self.buf += struct.pack(fmt, value)

    def string(self, s: str) -> None:
        raw = s.encode("utf-8")
        self.prim("uint32", len(raw) + 1)
        self.buf += raw + b"\0"

    def value(self, kind: str, v) -> None:
        m = _SEQ.match(kind)
        if m:
            items = _items(m.group(1), v)
            self.prim("uint32", len(items))
            for x in items:
                self.value(m.group(1), x)
            return
        m = _ARR.match(kind)
        if m:
            items = _items(m.group(1), v)
            if len(items) != int(m.group(2)):
                raise ValueError(f"array {kind} has {len(items)} elements")
            for x in items:
                self.value(m.group(1), x)
            return
        if _STR.match(kind):
            self.string(v)
            return
        if kind in PRIMITIVES:
            self.prim(kind, v)
            return
        if "/" in kind:
            self.message(v)
            return
        raise ValueError(f"unsupported type {kind}")

    def message(self, msg) -> None:
        for name, kind in msg.get_fields_and_field_types().items():
            self.value(kind, getattr(msg, name))


def _items(elem_kind: str, v) -> list:
    if isinstance(v, (bytes, bytearray)) and elem_kind in ("uint8", "octet", "byte", "char"):
        return list(v)
    return list(v)


def encode(msg) -> tuple[bytes, list[int]]:
    """(CDR bytes with the 4-byte CDR_LE header, padding offsets in those bytes)."""
    e = Encoder()
    e.message(msg)
    return bytes(b"\x00\x01\x00\x00" + e.buf), [p + 4 for p in e.padding]


def ranges(offsets: list[int]) -> list[tuple[int, int]]:
    """Consecutive offsets as (start, length) runs."""
    out: list[tuple[int, int]] = []
    for o in offsets:
        if out and out[-1][0] + out[-1][1] == o:
            out[-1] = (out[-1][0], out[-1][1] + 1)
        else:
            out.append((o, 1))
    return out


def message_type(type_name: str):
    """'sensor_msgs/Image' -> the rclpy class."""
    pkg, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.msg"), name)
