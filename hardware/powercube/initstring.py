"""The vendor init string (``PCube_openDevice(&dev, "ESD:2,1000")``) → a python-can bus.

Format ``<DEVICE>:<port>,<bit rate in kbit/s>`` (protocol reference §7). The mapping onto
python-can interfaces is the reference's inference (I) and is logged when used:

=============================  ===========================================================
``SOCKETCAN:can0,1000``        ``interface="socketcan", channel="can0"``; the bit rate is
                               set by the OS (``ip link set can0 type can bitrate 1000000``)
``PCAN:<n>,1000``              ``interface="pcan", channel="PCAN_USBBUS<n+1>"``; a
                               ``PCAN_…`` port is passed through as the channel name
``ESD:<net>,1000``             refused unless ``esd_channels`` maps the net to a SocketCAN
                               channel: python-can has no ESD NTCAN back-end
``RS232:…`` / ``CP5X11:…``     refused: not CAN
``VIRTUAL:<name>,1000``        modelctl extension: python-can's in-process virtual bus
``LOOPCAN:<name>,1000``        modelctl extension: the loopcan wire ``<name>`` between
                               processes of this machine (``hardware.loopcan``)
``KVASER:<n>,…`` ``IXXAT:<n>,…``  modelctl extensions: python-can's kvaser / ixxat
=============================  ===========================================================

A python-can configuration (a mapping with ``interface``, ``channel`` and optionally
``bitrate`` in bit/s plus any other keyword python-can takes) is used as given.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import can

from .errors import BusOpenError, InitStringError

log = logging.getLogger(__name__)

#: Bit rates of the modules in kbit/s (reference §1); libm5api's default is 250 (§1).
KBITRATES = (125, 250, 500, 1000)
DEFAULT_KBITRATE = 250


@dataclass(frozen=True)
class BusConfig:
    """What :func:`open_bus` passes to ``can.Bus``; ``bitrate`` is in bit/s (None: set by
    the OS, as for SocketCAN, or unknown)."""

    interface: str
    channel: Any
    bitrate: int | None = None
    extra: Mapping[str, Any] = field(default_factory=dict)
    source: str = ""

    def kwargs(self) -> dict[str, Any]:
        """Keyword arguments for ``can.Bus``."""
        kw: dict[str, Any] = {"interface": self.interface, "channel": self.channel, **self.extra}
        if self.bitrate is not None and self.interface != "socketcan":
            kw["bitrate"] = self.bitrate
        return kw


def _rate(text: str, source: str) -> int:
    text = text.strip()
    if not text:
        log.info("init string %r has no bit rate: using libm5api's default %d kbit/s",
                 source, DEFAULT_KBITRATE)
        return DEFAULT_KBITRATE * 1000
    try:
        kbit = int(text)
    except ValueError:
        raise InitStringError(
            f"init string {source!r}: bit rate {text!r} is not a number; use one of "
            f"{', '.join(map(str, KBITRATES))} (kbit/s), e.g. 'ESD:2,1000'") from None
    if kbit not in KBITRATES:
        raise InitStringError(
            f"init string {source!r}: bit rate {kbit} kbit/s is not one the modules support; "
            f"use one of {', '.join(map(str, KBITRATES))}")
    return kbit * 1000


def parse_init_string(
    text: str, *, esd_channels: Mapping[int, str] | None = None
) -> BusConfig:
    """Parse a vendor init string into a :class:`BusConfig` (reference §7)."""
    if not isinstance(text, str) or ":" not in text:
        raise InitStringError(
            f"init string {text!r} is not '<DEVICE>:<port>,<kbit/s>', e.g. 'ESD:2,1000', "
            "'PCAN:0,1000' or 'SOCKETCAN:can0,1000'")
    kind, _, rest = text.partition(":")
    port, _, rate_text = rest.partition(",")
    kind = kind.strip().upper()
    port = port.strip()
    if not port:
        raise InitStringError(f"init string {text!r} has no port after the ':'")
    if kind in ("RS232", "CP5X11"):
        raise InitStringError(
            f"init string {text!r}: {kind} is not a CAN device (serial/Profibus telegrams); "
            "this driver speaks CAN only: use a CAN adapter and e.g. 'SOCKETCAN:can0,1000'")
    bitrate = _rate(rate_text, text)
    if kind == "SOCKETCAN":
        if len(port) > 4:
            log.info("init string %r: libm5api would keep only %r of the interface name; "
                     "using the full name %r", text, port[:4], port)
        log.info("SocketCAN: the bit rate (%d kbit/s) must be set with 'ip link set %s type "
                 "can bitrate %d'", bitrate // 1000, port, bitrate)
        return BusConfig("socketcan", port, bitrate, source=text)
    if kind == "PCAN":
        if port.upper().startswith("PCAN_"):
            channel = port.upper()
        elif port.isdigit():
            channel = f"PCAN_USBBUS{int(port) + 1}"
            log.info("init string %r: PCAN net %s mapped to python-can channel %s "
                     "(inferred mapping, protocol reference §7)", text, port, channel)
        else:
            raise InitStringError(
                f"init string {text!r}: python-can's pcan interface has no device-file "
                f"channel like {port!r}; use 'PCAN:<n>,<kbit>' (n = 0 for PCAN_USBBUS1), "
                "'PCAN:PCAN_USBBUS1,1000', or 'SOCKETCAN:canN,…' with the kernel driver")
        return BusConfig("pcan", channel, bitrate, source=text)
    if kind == "ESD":
        try:
            net = int(port)
        except ValueError:
            net = 0  # libm5api's atoi turns '/dev/can0' into net 0 (reference §7)
        if esd_channels and net in esd_channels:
            log.info("init string %r: ESD net %d mapped to SocketCAN channel %s",
                     text, net, esd_channels[net])
            return BusConfig("socketcan", esd_channels[net], bitrate, source=text)
        raise InitStringError(
            f"init string {text!r}: python-can has no ESD NTCAN back-end; on Linux load the "
            f"esd SocketCAN driver and use 'SOCKETCAN:canN,{bitrate // 1000}', or map the "
            f"net to its channel (esd_channels={{{net}: 'can0'}}, CLI --esd-channel "
            f"{net}=can0)")
    if kind == "VIRTUAL":
        return BusConfig("virtual", port, bitrate, source=text)
    if kind == "LOOPCAN":
        return BusConfig("loopcan", port, bitrate, source=text)
    if kind in ("KVASER", "IXXAT"):
        try:
            channel: Any = int(port)
        except ValueError:
            channel = port
        return BusConfig(kind.lower(), channel, bitrate, source=text)
    raise InitStringError(
        f"init string {text!r}: unknown device type {kind!r}; use ESD, PCAN or SOCKETCAN "
        "(vendor types) or VIRTUAL, LOOPCAN, KVASER, IXXAT, or pass a python-can configuration")


def bus_config(
    spec: str | Mapping[str, Any] | BusConfig,
    *,
    esd_channels: Mapping[int, str] | None = None,
) -> BusConfig:
    """A :class:`BusConfig` from an init string, a python-can config mapping, or itself."""
    if isinstance(spec, BusConfig):
        return spec
    if isinstance(spec, str):
        return parse_init_string(spec, esd_channels=esd_channels)
    if isinstance(spec, Mapping):
        extra = dict(spec)
        interface = extra.pop("interface", None) or extra.pop("bustype", None)
        if not interface:
            raise InitStringError(
                f"python-can configuration {dict(spec)!r} has no 'interface'; "
                "e.g. {'interface': 'socketcan', 'channel': 'can0'}")
        if interface not in can.interfaces.BACKENDS:
            raise InitStringError(
                f"python-can has no interface {interface!r}; use one of "
                f"{', '.join(sorted(can.interfaces.BACKENDS))}")
        if "channel" not in extra:
            raise InitStringError(f"python-can configuration for {interface!r} has no 'channel'")
        channel = extra.pop("channel")
        bitrate = extra.pop("bitrate", None)
        if bitrate is not None:
            bitrate = int(bitrate)
            if bitrate // 1000 not in KBITRATES or bitrate % 1000:
                raise InitStringError(
                    f"bitrate {bitrate} bit/s is not one the modules support; use "
                    f"{', '.join(str(k * 1000) for k in KBITRATES)}")
        return BusConfig(str(interface), channel, bitrate, extra, source=repr(dict(spec)))
    raise InitStringError(f"cannot open a bus from {spec!r}: give an init string or a mapping")


def open_bus(config: BusConfig) -> can.BusABC:
    """Open ``config`` with python-can; any failure becomes one :class:`BusOpenError` line."""
    try:
        return can.Bus(**config.kwargs())
    except (can.CanError, OSError, ValueError, ImportError, NotImplementedError) as exc:
        reason = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        hint = {
            "socketcan": f"check the interface exists and is up ('ip link show {config.channel}')",
            "pcan": "check the PCAN-Basic library is installed and the adapter plugged in",
            "virtual": "the virtual channel name must be hashable",
        }.get(config.interface, "check the adapter, its driver and the channel name")
        raise BusOpenError(
            f"could not open python-can interface {config.interface!r} channel "
            f"{config.channel!r}: {reason}; {hint}") from None
