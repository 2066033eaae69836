"""CAN bus time of one control cycle, from bit-accurate frame lengths.

A classic CAN 2.0A data frame (11-bit id) carries SOF, 11 id bits, RTR, IDE, r0, 4 DLC bits,
8·n data bits and a 15-bit CRC (34 + 8n bits, all subject to bit stuffing), then CRC
delimiter, ACK slot, ACK delimiter and 7 EOF bits (10 bits, not stuffed), and 3 bits of
interframe space. A stuff bit follows every run of five equal bits, so the worst case adds
⌊(34 + 8n − 1)/4⌋ bits: 8·n + 47 + ⌊(33 + 8n)/4⌋ bits in all (135 bits for 8 data bytes).
:func:`frame_bits_exact` computes the real length of a given frame (CRC-15 and stuffing).

One control cycle of the driver (protocol reference §6.5) is, per joint, one extended step
command ``0B 10 <pos> <ms>`` (DLC 8) and its extended ACK (DLC 8), plus one start-motion
broadcast (DLC 2 as libm5api sends it, or 1).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

#: Bit rates the modules support, bit/s (protocol reference §1).
BITRATES: tuple[int, ...] = (125_000, 250_000, 500_000, 1_000_000)
#: Fraction of the bus-limited rate above which the driver warns (the issue's 70 %).
DEFAULT_LOAD_LIMIT = 0.70

_STUFFED_OVERHEAD = 34  # SOF..DLC (19) + CRC (15) for a standard data frame
_TAIL = 10  # CRC delimiter, ACK slot, ACK delimiter, EOF
_IFS = 3  # interframe space
_CRC15_POLY = 0x4599


def frame_bits_worst(dlc: int) -> int:
    """Worst-case length in bits of a standard data frame with ``dlc`` bytes, including
    worst-case stuffing and the 3-bit interframe space."""
    if not 0 <= dlc <= 8:
        raise ValueError(f"DLC {dlc} outside 0…8")
    stuffed = _STUFFED_OVERHEAD + 8 * dlc
    return stuffed + (stuffed - 1) // 4 + _TAIL + _IFS


def frame_bits_unstuffed(dlc: int) -> int:
    """Length in bits without any stuff bits (the lower bound)."""
    if not 0 <= dlc <= 8:
        raise ValueError(f"DLC {dlc} outside 0…8")
    return _STUFFED_OVERHEAD + 8 * dlc + _TAIL + _IFS


def _bits(value: int, width: int) -> list[int]:
    return [(value >> (width - 1 - i)) & 1 for i in range(width)]


def crc15(bits: Iterable[int]) -> int:
    """The CAN CRC-15 (polynomial 0x4599, initial value 0) of a bit sequence."""
    crc = 0
    for bit in bits:
        nxt = bit ^ ((crc >> 14) & 1)
        crc = (crc << 1) & 0x7FFF
        if nxt:
            crc ^= _CRC15_POLY
    return crc


def stuffed_bit_count(bits: Sequence[int]) -> int:
    """Number of stuff bits a transmitter inserts into ``bits`` (after 5 equal bits, the
    stuff bit itself starting the next run)."""
    count = 0
    run_bit = -1
    run_len = 0
    for bit in bits:
        if bit == run_bit:
            run_len += 1
        else:
            run_bit, run_len = bit, 1
        if run_len == 5:
            count += 1
            run_bit, run_len = 1 - bit, 1  # the inserted complement bit
    return count


def frame_bits_exact(arbitration_id: int, data: bytes | bytearray) -> int:
    """Exact length in bits of this standard data frame on the wire (stuffing computed on
    SOF … CRC), plus the 3-bit interframe space."""
    if not 0 <= arbitration_id <= 0x7FF:
        raise ValueError(f"id 0x{arbitration_id:X} is not an 11-bit id")
    if len(data) > 8:
        raise ValueError("more than 8 data bytes")
    head = [0, *_bits(arbitration_id, 11), 0, 0, 0, *_bits(len(data), 4)]
    for byte in data:
        head += _bits(byte, 8)
    stream = head + _bits(crc15(head), 15)
    return len(stream) + stuffed_bit_count(stream) + _TAIL + _IFS


def cycle_frame_dlcs(n_joints: int, broadcast_dlc: int = 2) -> list[int]:
    """DLCs of one control cycle: per joint a step command and its ACK (8 + 8), and the
    start broadcast."""
    if n_joints < 1:
        raise ValueError("at least one joint")
    return [8, 8] * n_joints + [broadcast_dlc]


@dataclass(frozen=True)
class CycleBudget:
    """Bus time of one control cycle at one bit rate."""

    bitrate: int
    n_joints: int
    bits: int
    seconds: float
    max_rate_hz: float
    load_limit: float

    @property
    def recommended_rate_hz(self) -> float:
        """The highest rate that keeps the bus below ``load_limit`` (e.g. 70 %)."""
        return self.max_rate_hz * self.load_limit

    def load(self, rate_hz: float) -> float:
        """Bus load (0…1+) at ``rate_hz`` cycles per second."""
        return rate_hz * self.seconds


def cycle_budget(
    n_joints: int,
    bitrate: int,
    *,
    broadcast_dlc: int = 2,
    extra_dlcs: Sequence[int] = (),
    load_limit: float = DEFAULT_LOAD_LIMIT,
) -> CycleBudget:
    """Worst-case bus time of one cycle for ``n_joints`` joints at ``bitrate`` bit/s;
    ``extra_dlcs`` adds frames (e.g. ``(2, 8)`` for a gripper GET 0x62 and its reply)."""
    if bitrate <= 0:
        raise ValueError("bit rate must be positive")
    bits = sum(frame_bits_worst(d) for d in (*cycle_frame_dlcs(n_joints, broadcast_dlc),
                                              *extra_dlcs))
    seconds = bits / bitrate
    return CycleBudget(bitrate, n_joints, bits, seconds, 1.0 / seconds, load_limit)


def budget_table(
    n_joints: int, bitrates: Sequence[int] = BITRATES, **kwargs: object
) -> list[CycleBudget]:
    """:func:`cycle_budget` at each supported bit rate."""
    return [cycle_budget(n_joints, b, **kwargs) for b in bitrates]  # type: ignore[arg-type]


def rate_warning(
    rate_hz: float, n_joints: int, bitrate: int, *, load_limit: float = DEFAULT_LOAD_LIMIT,
    broadcast_dlc: int = 2, extra_dlcs: Sequence[int] = (),
) -> str | None:
    """A warning text when ``rate_hz`` exceeds ``load_limit`` of the bus-limited rate,
    else None."""
    b = cycle_budget(n_joints, bitrate, broadcast_dlc=broadcast_dlc, extra_dlcs=extra_dlcs,
                     load_limit=load_limit)
    if rate_hz > b.recommended_rate_hz:
        return (f"control rate {rate_hz:g} Hz uses {b.load(rate_hz):.0%} of the "
                f"{bitrate // 1000} kbit/s bus for {n_joints} joints (worst case "
                f"{b.bits} bits/cycle, max {b.max_rate_hz:.0f} Hz); keep it below "
                f"{b.recommended_rate_hz:.0f} Hz ({load_limit:.0%})")
    return None


def format_table(n_joints: int, **kwargs: object) -> str:
    """A Markdown table of :func:`budget_table`, as recorded in docs/performance.md."""
    rows = ["| bit rate | bits/cycle (worst case) | bus time/cycle | max rate | 70 % rate |",
            "|---|---|---|---|---|"]
    for b in budget_table(n_joints, **kwargs):  # type: ignore[arg-type]
        rows.append(f"| {b.bitrate // 1000} kbit/s | {b.bits} | {b.seconds * 1e3:.3f} ms | "
                    f"{b.max_rate_hz:.0f} Hz | {b.recommended_rate_hz:.0f} Hz |")
    return "\n".join(rows)
