"""Bus budget: frame lengths against the CAN 2.0A frame format and the CRC-15 catalogue."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from hardware.powercube import budget as b


def test_crc15_check_value() -> None:
    # CRC-15/CAN catalogue check value for the ASCII string "123456789" is 0x059E
    bits = [(byte >> (7 - i)) & 1 for byte in b"123456789" for i in range(8)]
    assert b.crc15(bits) == 0x059E


@pytest.mark.parametrize(
    ("bits", "stuffed"),
    [
        ([0] * 4, 0),
        ([0] * 5, 1),
        ([0] * 10, 2),  # 00000(1)00000(1)
        ([0, 0, 0, 0, 0, 1, 1, 1, 1], 2),  # the stuff bit starts the run of ones
        ([1, 0] * 20, 0),
    ],
)
def test_stuff_bit_counting(bits: list[int], stuffed: int) -> None:
    assert b.stuffed_bit_count(bits) == stuffed


@pytest.mark.parametrize(("dlc", "bits"), [(0, 55), (1, 65), (2, 75), (8, 135)])
def test_worst_case_lengths(dlc: int, bits: int) -> None:
    # 8n + 47 + floor((34 + 8n - 1) / 4): 135 bits for an 8-byte standard frame
    assert b.frame_bits_worst(dlc) == bits
    assert b.frame_bits_unstuffed(dlc) == 47 + 8 * dlc


def test_exact_length_of_all_zero_frame() -> None:
    # id 0, DLC 0: 34 zero bits (SOF..CRC; the CRC of zeros is 0); each stuffed 1 starts a
    # run of its own, so a stuff bit follows every 5 zeros: floor(34 / 5) = 6 stuff bits
    assert b.frame_bits_exact(0x000, b"") == 34 + 6 + 13


@given(st.integers(0, 0x7FF), st.binary(max_size=8))
def test_exact_between_bounds(arb: int, data: bytes) -> None:
    exact = b.frame_bits_exact(arb, data)
    assert b.frame_bits_unstuffed(len(data)) <= exact <= b.frame_bits_worst(len(data))


def test_cycle_budget_five_joints() -> None:
    budget = b.cycle_budget(5, 1_000_000)
    assert budget.bits == 5 * (135 + 135) + 75
    assert budget.seconds == pytest.approx(1425e-6)
    assert budget.max_rate_hz == pytest.approx(1e6 / 1425)
    assert budget.recommended_rate_hz == pytest.approx(0.7e6 / 1425)
    slow = b.cycle_budget(5, 125_000)
    assert slow.max_rate_hz == pytest.approx(125_000 / 1425)
    assert b.cycle_budget(5, 1_000_000, broadcast_dlc=1).bits == 1425 - 10
    assert b.cycle_budget(5, 1_000_000, extra_dlcs=(2, 8)).bits == 1425 + 75 + 135


def test_rate_warning_threshold() -> None:
    assert b.rate_warning(400, 5, 1_000_000) is None
    text = b.rate_warning(500, 5, 1_000_000)
    assert text is not None and "70%" in text and "1000 kbit/s" in text
    assert b.rate_warning(100, 5, 125_000) is not None


def test_table_has_every_bitrate() -> None:
    table = b.format_table(5)
    for rate in ("125 kbit/s", "250 kbit/s", "500 kbit/s", "1000 kbit/s"):
        assert rate in table
