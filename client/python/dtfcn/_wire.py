"""Protobuf wire encoding of the few fields the client writes by hand.

Positions are packed floats: written straight from a float32 buffer they
cost one copy, where filling a repeated field costs a Python float per
value. A message field that occurs twice is merged by the parser, so a
request serialized by protobuf plus a hand-written positions field is one
valid message.
"""
from __future__ import annotations

import numpy as np

_LEN = 2  # wire type of length-delimited fields
_VARINT = 0


def varint(value: int) -> bytes:
    out = bytearray()
    while True:
        low = value & 0x7F
        value >>= 7
        if value:
            out.append(low | 0x80)
        else:
            out.append(low)
            return bytes(out)


def length_delimited(field: int, payload: bytes) -> bytes:
    return varint(field << 3 | _LEN) + varint(len(payload)) + payload


def packed_floats(field: int, values: np.ndarray) -> bytes:
    """values: float32; written little-endian as protobuf requires."""
    return length_delimited(field, np.ascontiguousarray(values, dtype="<f4").tobytes())


def packed_bools(field: int, values) -> bytes:
    return length_delimited(field, bytes(1 if v else 0 for v in values))


def int_field(field: int, value: int) -> bytes:
    return varint(field << 3 | _VARINT) + varint(value) if value else b""


def read_varint_field(data: bytes, wanted: int) -> int:
    """The value of varint field `wanted` of a message, 0 when absent (the
    health response's status is its only field)."""
    i, result = 0, 0
    while i < len(data):
        key, i = _read_varint(data, i)
        field, wire = key >> 3, key & 7
        if wire == _VARINT:
            value, i = _read_varint(data, i)
            if field == wanted:
                result = value
        elif wire == _LEN:
            size, i = _read_varint(data, i)
            i += size
        elif wire == 1:
            i += 8
        elif wire == 5:
            i += 4
        else:
            raise ValueError(f"unexpected wire type {wire}")
    return result


def _read_varint(data: bytes, i: int):
    shift, value = 0, 0
    while True:
        byte = data[i]
        i += 1
        value |= (byte & 0x7F) << shift
        if not byte & 0x80:
            return value, i
        shift += 7
