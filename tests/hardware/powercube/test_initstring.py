"""Vendor init strings (reference §7) → python-can configurations."""

from __future__ import annotations

import pytest

from hardware.powercube.errors import BusOpenError, InitStringError
from hardware.powercube.initstring import bus_config, open_bus, parse_init_string


def test_socketcan() -> None:
    c = parse_init_string("SOCKETCAN:can0,1000")
    assert (c.interface, c.channel, c.bitrate) == ("socketcan", "can0", 1_000_000)
    assert "bitrate" not in c.kwargs()  # set by the OS (reference §7)


def test_pcan_numeric_and_named() -> None:
    c = parse_init_string("PCAN:0,500")
    assert (c.interface, c.channel, c.bitrate) == ("pcan", "PCAN_USBBUS1", 500_000)
    assert c.kwargs()["bitrate"] == 500_000
    assert parse_init_string("pcan:PCAN_USBBUS2,250").channel == "PCAN_USBBUS2"
    with pytest.raises(InitStringError, match="device-file"):
        parse_init_string("PCAN:/dev/pcan1,1000")


def test_esd_is_refused_with_a_fix_or_mapped() -> None:
    with pytest.raises(InitStringError, match=r"no ESD NTCAN back-end.*SOCKETCAN:canN,1000"):
        parse_init_string("ESD:2,1000")
    c = parse_init_string("ESD:2,1000", esd_channels={2: "can1"})
    assert (c.interface, c.channel, c.bitrate) == ("socketcan", "can1", 1_000_000)


@pytest.mark.parametrize(
    ("text", "match"),
    [("FOO:1,1000", "unknown device type"), ("RS232:1,9600", "not a CAN device"),
     ("ESD2,1000", "is not '<DEVICE>"), ("SOCKETCAN:can0,300", "not one the modules"),
     ("SOCKETCAN:can0,fast", "not a number"), ("PCAN:,1000", "no port")],
)
def test_bad_init_strings(text: str, match: str) -> None:
    with pytest.raises(InitStringError, match=match):
        parse_init_string(text)


def test_default_bitrate_is_libm5api_default() -> None:
    assert parse_init_string("SOCKETCAN:can0").bitrate == 250_000


def test_mapping_configs() -> None:
    c = bus_config({"interface": "kvaser", "channel": 0, "bitrate": 1_000_000})
    assert c.kwargs() == {"interface": "kvaser", "channel": 0, "bitrate": 1_000_000}
    with pytest.raises(InitStringError, match="no interface 'esd'"):
        bus_config({"interface": "esd", "channel": 0})
    with pytest.raises(InitStringError, match="no 'channel'"):
        bus_config({"interface": "virtual"})
    with pytest.raises(InitStringError, match="bitrate"):
        bus_config({"interface": "virtual", "channel": "x", "bitrate": 300_000})


def test_open_virtual_and_bad_socketcan() -> None:
    bus = open_bus(bus_config("VIRTUAL:initstring-test,1000"))
    bus.shutdown()
    with pytest.raises(BusOpenError, match=r"'socketcan' channel 'nosuchcan9'.*ip link show"):
        open_bus(bus_config("SOCKETCAN:nosuchcan9,1000"))
