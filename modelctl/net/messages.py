"""The messages between the operator's station and the arm's station, versioned, binary.

Two messages cross the link every cycle (little-endian, fixed layouts, :mod:`struct`):

- :class:`Reading` (operator → arm, key ``<prefix>/master``): one reading of the master with
  its sequence number ``seq`` and the operator's send time ``t_send`` (the operator's
  monotonic clock, s), plus the echo of the newest arm state the operator has received
  (``echo_seq``, and ``echo_t_recv``: when it arrived, operator clock). The echo lets the arm
  estimate the clock offset between the two machines (NTP-style, :mod:`.clock_sync`).
- :class:`ArmState` (arm → operator, key ``<prefix>/arm/state``): what the arm's side
  measured and decided this cycle (measured and sent joints, cutter tip, the force the
  operator's hand is to feel (N, the Omni's device frame; zero without force feedback),
  verdict, margins, per-station progress, the link's state and figures), with the echo of
  the newest reading
  it used (``echo_seq``, its ``t_send``, and ``echo_t_recv``: when it arrived, arm clock) and
  its own send time ``t_send`` (arm clock). Read-only: the operator's side only shows it.

Plus two rare JSON messages: the arm's description (``<prefix>/arm/info``: joint, rule,
status and station names, once a second) and its end (``<prefix>/arm/end``: end reason,
halt, the figures of the session).

Decoding never trusts its input: a wrong magic, version, length or a non-finite number
raises :class:`MessageError` (one line); the arm's side counts and drops such messages.
SI units (rad, m, s) throughout.
"""

from __future__ import annotations

import json
import math
import struct
from dataclasses import dataclass, field
from typing import Any

import numpy as np

#: the version of the layouts below; a message of another version is refused
VERSION = 2
#: joints in every reading (the Omni's θ1 … θ6)
READING_JOINTS = 6
#: the highest button mask a reading may carry (OpenHaptics reports four buttons)
MAX_BUTTONS = 0xF

_READING = struct.Struct("<2sBBQdqd6dI")
_READING_MAGIC = b"MR"
_STATE_HEAD = struct.Struct("<2sBBBBBBQddQqdddddIIII")
_STATE_MAGIC = b"AS"

#: Reading.flags bit: the operator has finished (the arm's session may end; it never moves
#: the arm)
OPERATOR_DONE = 1 << 0

#: ArmState.flags bits
ENGAGED = 1 << 0
HOLDING = 1 << 1
SYNCED = 1 << 2

#: the link's state as the arm's side sees it (ArmState.link)
LINK_STATES = ("waiting", "fresh", "stale", "down")

#: ArmState.progress bits of one station
RED_CUT = 1 << 0
KNOCKED = 1 << 1
FORFEITED = 1 << 2
FALLEN = 1 << 3


class MessageError(ValueError):
    """A message that is not a valid one of this version (one line)."""


@dataclass(slots=True)
class Reading:
    seq: int
    t_send: float
    joints: np.ndarray
    buttons: int
    echo_seq: int = -1
    echo_t_recv: float = math.nan
    flags: int = 0

    def encode(self) -> bytes:
        return encode_reading(self.seq, self.t_send, self.joints, self.buttons,
                              self.echo_seq, self.echo_t_recv, self.flags)


def encode_reading(seq: int, t_send: float, joints: np.ndarray, buttons: int,
                   echo_seq: int = -1, echo_t_recv: float = math.nan, flags: int = 0) -> bytes:
    j = joints
    return _READING.pack(_READING_MAGIC, VERSION, flags, seq, t_send, echo_seq, echo_t_recv,
                         float(j[0]), float(j[1]), float(j[2]), float(j[3]), float(j[4]),
                         float(j[5]), buttons)


READING_SIZE = _READING.size


def decode_reading(data: bytes) -> Reading:
    """A :class:`Reading` from ``data``; :class:`MessageError` if it is not a valid one."""
    if len(data) != _READING.size:
        raise MessageError(f"reading of {len(data)} bytes; a version-{VERSION} reading has "
                           f"{_READING.size}")
    magic, version, flags, seq, t_send, echo_seq, echo_t, *rest = _READING.unpack(data)
    if magic != _READING_MAGIC:
        raise MessageError(f"not a master reading (magic {magic!r})")
    if version != VERSION:
        raise MessageError(f"reading of version {version}; this station speaks version "
                           f"{VERSION}: run the same modelctl on both stations")
    joints = np.array(rest[:READING_JOINTS], dtype=float)
    buttons = int(rest[READING_JOINTS])
    if not math.isfinite(t_send):
        raise MessageError("reading with a non-finite send time")
    if not np.isfinite(joints).all():
        raise MessageError("reading with non-finite joint angles")
    if buttons > MAX_BUTTONS:
        raise MessageError(f"reading with button mask {buttons:#x} (at most {MAX_BUTTONS:#x})")
    if flags & ~OPERATOR_DONE:
        raise MessageError(f"reading with unknown flags {flags:#x}")
    return Reading(seq, t_send, joints, buttons, echo_seq, echo_t, flags)


@dataclass(slots=True)
class ArmState:
    """One state of the arm's side (see the module docstring)."""

    seq: int
    t_send: float
    loop_t: float
    cycles: int
    status: int
    flags: int
    link: int
    echo_seq: int
    echo_t_send: float
    echo_t_recv: float
    delay: float
    jitter: float
    offset: float
    unsafe_commands: int
    holds: int
    dropped: int
    refused: int
    q_meas: np.ndarray = field(default_factory=lambda: np.zeros(0))
    q_sent: np.ndarray = field(default_factory=lambda: np.zeros(0))
    tip: np.ndarray = field(default_factory=lambda: np.zeros(3))
    force: np.ndarray = field(default_factory=lambda: np.zeros(3))
    margins: np.ndarray = field(default_factory=lambda: np.zeros(0))
    progress: bytes = b""
    black_cut: bytes = b""

    @property
    def engaged(self) -> bool:
        return bool(self.flags & ENGAGED)

    @property
    def holding(self) -> bool:
        return bool(self.flags & HOLDING)

    @property
    def link_state(self) -> str:
        return LINK_STATES[self.link] if 0 <= self.link < len(LINK_STATES) else "?"


class StateEncoder:
    """Packs :class:`ArmState` messages of one layout (``nv`` joints, ``nr`` rules, ``ns``
    stations) into one buffer it reuses (the loop allocates nothing per cycle for it)."""

    def __init__(self, nv: int, nr: int, ns: int) -> None:
        if max(nv, nr, ns) > 255:
            raise ValueError("at most 255 joints, rules and stations in a state message")
        self.nv, self.nr, self.ns = nv, nr, ns
        self.size = _STATE_HEAD.size + 8 * (2 * nv + 6 + nr) + 2 * ns
        self.buf = bytearray(self.size)
        self._arr = struct.Struct(f"<{2 * nv + 6 + nr}d")
        self._bytes = struct.Struct(f"<{ns}s{ns}s")

    def encode(self, s: ArmState) -> bytes:
        _STATE_HEAD.pack_into(self.buf, 0, _STATE_MAGIC, VERSION, self.nv, self.nr, self.ns,
                              s.status, (s.flags & 0x0F) | (s.link << 4), s.seq,
                              s.t_send, s.loop_t, s.cycles,
                              s.echo_seq, s.echo_t_send, s.echo_t_recv, s.delay, s.jitter,
                              s.offset, s.unsafe_commands, s.holds, s.dropped, s.refused)
        off = _STATE_HEAD.size
        self._arr.pack_into(self.buf, off, *s.q_meas, *s.q_sent, *s.tip, *s.force, *s.margins)
        off += self._arr.size
        self._bytes.pack_into(self.buf, off, s.progress, s.black_cut)
        return bytes(self.buf)


def decode_state(data: bytes) -> ArmState:
    """An :class:`ArmState` from ``data``; :class:`MessageError` if it is not a valid one."""
    if len(data) < _STATE_HEAD.size:
        raise MessageError(f"arm state of {len(data)} bytes is shorter than its header")
    (magic, version, nv, nr, ns, status, flags, seq, t_send, loop_t, cycles, echo_seq,
     echo_t_send, echo_t_recv, delay, jitter, offset, unsafe, holds, dropped,
     refused) = _STATE_HEAD.unpack_from(data, 0)
    if magic != _STATE_MAGIC:
        raise MessageError(f"not an arm state (magic {magic!r})")
    if version != VERSION:
        raise MessageError(f"arm state of version {version}; this station speaks version "
                           f"{VERSION}: run the same modelctl on both stations")
    n = 2 * nv + 6 + nr
    size = _STATE_HEAD.size + 8 * n + 2 * ns
    if len(data) != size:
        raise MessageError(f"arm state of {len(data)} bytes; its header says {size}")
    off = _STATE_HEAD.size
    arr = np.frombuffer(data, dtype="<f8", count=n, offset=off).astype(float)
    off += 8 * n
    force = arr[2 * nv + 3:2 * nv + 6]
    if not np.isfinite(force).all():
        raise MessageError("arm state with a non-finite force")
    progress = bytes(data[off:off + ns])
    black = bytes(data[off + ns:off + 2 * ns])
    link = (flags >> 4) & 0x3
    return ArmState(seq, t_send, loop_t, cycles, status, flags & 0x0F, link, echo_seq,
                    echo_t_send, echo_t_recv, delay, jitter, offset,
                    unsafe, holds, dropped, refused,
                    q_meas=arr[:nv], q_sent=arr[nv:2 * nv], tip=arr[2 * nv:2 * nv + 3],
                    force=force, margins=arr[2 * nv + 6:], progress=progress, black_cut=black)


def encode_json(obj: dict[str, Any]) -> bytes:
    return json.dumps({"version": VERSION, **obj}, allow_nan=False).encode()


def decode_json(data: bytes, what: str) -> dict[str, Any]:
    try:
        obj = json.loads(bytes(data).decode())
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise MessageError(f"{what}: not JSON ({exc})") from None
    if not isinstance(obj, dict) or obj.get("version") != VERSION:
        raise MessageError(f"{what}: not a version-{VERSION} message")
    return obj
