"""The wire format of ``vnsim live``: one UDP datagram per message, version 2.

Every datagram is a fixed little-endian header, a payload and a CRC-32 trailer
(:func:`zlib.crc32` of header and payload)::

    offset size field        meaning
    0      2    magic        b"VN"
    2      1    version      2 (:data:`VERSION`; 2 added the heartbeat)
    3      1    type         1 data, 2 ack, 3 control, 4 geometry, 5 heartbeat (:class:`Type`)
    4      1    flags        bit 0 RESEND (the same message sent again after a timeout),
                             bit 1 PUBLISH (geometry of a grid step, not of a transmission),
                             bit 2 BYE (heartbeat: the sender is done and leaves),
                             bit 3 BUSY (heartbeat: the sender is setting up, e.g. compiling)
    5      1    j            packet index 1..R̄ (data); 0 on a data datagram is the end of the
                             transmission's R̄ slots (sent by the channel; carries no bits)
    6      1    Rbar         R̄, packets per transmission
    7      1    reserved     0
    8      2    link         link id (the path index mod 2**16)
    10     2    length       payload length in bytes
    12     4    seq          sequence number of the sender (u32, per node, +1 per datagram)
    16     4    k            transmission index (u32)
    20     8    send_ns      send time, ``time.monotonic_ns()`` of the sender (u64)
    28     n    payload      by type, below
    28+n   4    crc32        CRC-32 of bytes 0 .. 28+n−1

Payloads (little-endian):

* data ``j >= 1``: ``t_k`` (f64, s), grid step ``i_k`` (u32), then packet ``j``'s bit of each
  transmitted component, packed LSB first into ``ceil(n_tx / 8)`` bytes (component ``c`` is
  bit ``c % 8`` of byte ``c // 8``); data ``j = 0``: ``t_k``, ``i_k``;
* ack: ``R_k`` (u8), the packets the decoder used;
* control: ``x̂(t_k^+)`` (``n_tx`` × f64) and ``U(t_k^+)`` (f64): the estimate the vehicle's
  control law ``κ(x̂)`` uses until the next transmission;
* geometry: ``t`` (f64), ``L`` (f64, m), ``α`` (f64, rad), grid step ``i`` (u32);
* heartbeat: the sender's role (u8: 1 vehicle, 2 channel, 3 controller, :data:`ROLES`),
  sent straight to each of the other two nodes (:mod:`vnsim.live.heartbeat`).

A datagram that fails any check (length, CRC, magic, version, type, payload length for its
type) raises :class:`Malformed` with the reason, which the nodes count and drop.
"""

from __future__ import annotations

import enum
import struct
import zlib
from typing import NamedTuple

MAGIC = b"VN"
VERSION = 2
HEADER = struct.Struct("<2sBBBBBBHHIIQ")
CRC = struct.Struct("<I")
F_RESEND = 1
F_PUBLISH = 2
F_BYE = 4
F_BUSY = 8
#: the roles by their number in a heartbeat (1, 2, 3)
ROLES = ("vehicle", "channel", "controller")
#: the most bytes a datagram of ours may have (header, 2**16 − 1 payload bytes, CRC)
MAX_DATAGRAM = HEADER.size + 0xFFFF + CRC.size

_T_I = struct.Struct("<dI")
_GEOM = struct.Struct("<dddI")
_ACK = struct.Struct("<B")


class Type(enum.IntEnum):
    """Message types."""

    DATA = 1
    ACK = 2
    CONTROL = 3
    GEOMETRY = 4
    HEARTBEAT = 5


class Malformed(ValueError):
    """A datagram that is not a valid message; ``reason`` is one of :data:`REASONS`."""

    def __init__(self, reason: str):
        super().__init__(reason)
        self.reason = reason


#: why a datagram is dropped as malformed (the counters of live.json)
REASONS = ("length", "crc", "magic", "version", "type", "payload")


class Message(NamedTuple):
    """A decoded datagram."""

    type: Type
    flags: int
    j: int
    Rbar: int
    link: int
    seq: int
    k: int
    send_ns: int
    payload: bytes


def encode(type_: Type, *, flags: int = 0, j: int = 0, Rbar: int = 0, link: int = 0, seq: int = 0, k: int = 0,
           send_ns: int = 0, payload: bytes = b"") -> bytes:
    """One datagram: header, payload, CRC-32."""
    head = HEADER.pack(MAGIC, VERSION, int(type_), flags, j, Rbar, 0, link & 0xFFFF, len(payload),
                       seq & 0xFFFFFFFF, k & 0xFFFFFFFF, send_ns & 0xFFFFFFFFFFFFFFFF)
    body = head + payload
    return body + CRC.pack(zlib.crc32(body))


def _payload_size(type_: Type, j: int, n_tx: int) -> int:
    if type_ is Type.DATA:
        return _T_I.size + (bits_bytes(n_tx) if j >= 1 else 0)
    if type_ is Type.ACK:
        return _ACK.size
    if type_ is Type.CONTROL:
        return 8 * (n_tx + 1)
    if type_ is Type.HEARTBEAT:
        return _ACK.size
    return _GEOM.size


_TYPES = {int(t): t for t in Type}
_FRAME = HEADER.size + CRC.size


def decode(data: bytes, n_tx: int | None = None) -> Message:
    """Check and decode one datagram; ``n_tx`` (components) also checks the payload length.

    Raises :class:`Malformed`: the checks run in the order of :data:`REASONS`.
    """
    n = len(data)
    if n < _FRAME:
        raise Malformed("length")
    (magic, version, type_, flags, j, Rbar, _, link, length, seq, k, send_ns) = HEADER.unpack_from(data)
    if n != _FRAME + length:
        raise Malformed("length")
    if CRC.unpack_from(data, n - CRC.size)[0] != zlib.crc32(memoryview(data)[:-CRC.size]):
        raise Malformed("crc")
    if magic != MAGIC:
        raise Malformed("magic")
    if version != VERSION:
        raise Malformed("version")
    t = _TYPES.get(type_)
    if t is None:
        raise Malformed("type")
    if n_tx is not None and length != _payload_size(t, j, n_tx):
        raise Malformed("payload")
    return Message(t, flags, j, Rbar, link, seq, k, send_ns, bytes(data[HEADER.size:HEADER.size + length]))


def bits_bytes(n_tx: int) -> int:
    """Bytes that carry one bit of each of ``n_tx`` components."""
    return (n_tx + 7) // 8


def pack_bits(bits) -> bytes:
    """Packet ``j``'s bits (one 0/1 per component) packed LSB first."""
    out = bytearray(bits_bytes(len(bits)))
    for c, b in enumerate(bits):
        if b:
            out[c // 8] |= 1 << (c % 8)
    return bytes(out)


def unpack_bits(data: bytes, n_tx: int) -> list[int]:
    """Inverse of :func:`pack_bits`."""
    return [(data[c // 8] >> (c % 8)) & 1 for c in range(n_tx)]


def data_payload(t: float, i: int, bits=None) -> bytes:
    """Payload of a data datagram (``bits=None``: the end-of-transmission marker ``j = 0``)."""
    return _T_I.pack(t, i) + (pack_bits(bits) if bits is not None else b"")


def read_data(payload: bytes, n_tx: int):
    """``(t_k, i_k, bits or None)`` of a data payload."""
    t, i = _T_I.unpack_from(payload)
    rest = payload[_T_I.size:]
    return t, i, (unpack_bits(rest, n_tx) if rest else None)


def geometry_payload(t: float, L: float, alpha: float, i: int) -> bytes:
    return _GEOM.pack(t, L, alpha, i)


def read_geometry(payload: bytes):
    """``(t, L, α, i)``."""
    return _GEOM.unpack(payload)


def ack_payload(R: int) -> bytes:
    return _ACK.pack(R)


def read_ack(payload: bytes) -> int:
    return _ACK.unpack(payload)[0]


def control_payload(xh, U: float) -> bytes:
    vals = [float(v) for v in xh] + [float(U)]
    return struct.pack(f"<{len(vals)}d", *vals)


def read_control(payload: bytes, n_tx: int):
    """``(x̂⁺ list, U⁺)``."""
    vals = struct.unpack(f"<{n_tx + 1}d", payload)
    return list(vals[:n_tx]), vals[n_tx]


def heartbeat_payload(role: str) -> bytes:
    """Payload of a heartbeat from ``role`` (one of :data:`ROLES`)."""
    return _ACK.pack(ROLES.index(role) + 1)


def read_heartbeat(payload: bytes):
    """The sender's role of a heartbeat payload; None for a number that names no role."""
    n = _ACK.unpack(payload)[0]
    return ROLES[n - 1] if 1 <= n <= len(ROLES) else None
