"""Latency the network adds between the operator's station and the arm's loop, loopback.

The operator's station runs in its own process (``modelctl operator --master sim --rate
1000``: 1 kHz publishing, the Omni's servo rate); this process is the arm's side: a
:class:`~modelctl.net.master.ZenohMaster` read by a 100 Hz loop that also publishes a
(minimal) arm state every cycle, so the clock exchange runs as in a session. Both processes
read the same ``CLOCK_MONOTONIC`` (one machine), so the true clock offset is 0 and the
figures below are exact, not estimates:

- transport: a reading's publish (``t_send``) to its arrival in the arm's process;
- use: a reading's publish to the loop's ``read()`` that hands it to the loop (includes the
  wait for the next reading: at 1 kHz up to 1 ms);
- the estimated clock offset (should be ≈ 0) and the arm side's own one-way delay figures.

Once over plain TCP, once over mutual TLS with the access control list (a test set made
with ``modelctl certs``). Printed beside their ratio to the reference call (bench/reference.py).
Run: ``python -m bench net``.
"""

from __future__ import annotations

import math
import socket
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from modelctl.clock import RealClock
from modelctl.net.certs import create_cert_set
from modelctl.net.link import Endpoint, LinkOptions, TlsFiles
from modelctl.net.master import ZenohMaster
from modelctl.net.messages import ArmState, StateEncoder

from .reference import ratio, reference_us

SECONDS = 12.0
LOOP_HZ = 100.0


def _port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _fmt(a: np.ndarray, ref: float) -> str:
    med, p99 = float(np.median(a)), float(np.percentile(a, 99))
    return (f"median {med:.0f} µs ({ratio(med, ref)}), p99 {p99:.0f} µs ({ratio(p99, ref)}), "
            f"max {a.max():.0f} µs, n {len(a)}")


def main() -> None:
    ref = reference_us()
    print(f"reference (FK + frame Jacobian): {ref:.1f} µs")
    print("\n### plain tcp, loopback")
    _run(ref, None)
    with tempfile.TemporaryDirectory() as tmp:
        create_cert_set(Path(tmp))
        print("\n### mutual TLS + access control, loopback")
        _run(ref, Path(tmp))


def _run(ref: float, tls: Path | None) -> None:
    port = _port()
    clock = RealClock()
    proto = "tls" if tls is not None else "tcp"
    link = LinkOptions(Endpoint(proto, "127.0.0.1", port), listen=True,
                       tls=TlsFiles.in_dir(tls, "arm") if tls is not None else None)
    master = ZenohMaster(clock, link)
    arrivals: list[float] = []
    orig = master._on_sample

    def on_sample(sample: object) -> None:     # the transport time of every reading
        seq = master._last_seq
        orig(sample)
        latest = master._latest
        if latest is not None and latest[0] != seq:
            arrivals.append(latest[2] - latest[1])

    master._sub.undeclare()
    master._sub = master.session.declare_subscriber(link.key("master"), on_sample)
    pub = master.session.declare_publisher(link.key("arm/state"))
    enc = StateEncoder(0, 0, 0)
    st = ArmState(0, 0.0, 0.0, 0, 0, 0, 0, -1, math.nan, math.nan, math.nan, math.nan,
                  math.nan, 0, 0, 0, 0)
    op = subprocess.Popen([sys.executable, "-m", "modelctl", "operator", "--connect",
                           f"{proto}/127.0.0.1:{port}", "--master", "sim", "--rate", "1000",
                           "--duration", str(SECONDS), "--quiet",
                           *(["--tls", str(tls)] if tls is not None else [])],
                          stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    use: list[float] = []
    period = 1.0 / LOOP_HZ
    try:
        t_end = clock.now() + SECONDS + 10.0
        next_t = clock.now()
        while clock.now() < t_end and op.poll() is None:
            try:
                master.read()
            except Exception:
                break
            now = clock.now()
            if not master.holding and master.sync.synced:
                use.append(now - master.used_t_send)
            echo = master.echo()
            st.seq += 1
            st.echo_seq, st.echo_t_send, st.echo_t_recv = echo
            st.t_send = clock.now()
            pub.put(enc.encode(st))
            master.state_sent(st.seq, echo, st.t_send)
            next_t += period
            clock.sleep_until(next_t)
        out, _ = op.communicate(timeout=30)
    finally:
        op.kill()
    stats = master.stats()
    master.close()
    n_pub = master.received
    print(f"operator: {out.strip().splitlines()[0] if out.strip() else '?'}")
    print(f"readings received {n_pub} in {SECONDS:g} s ({n_pub / SECONDS:.0f} Hz), accepted "
          f"{stats['accepted']}, dropped {stats['dropped']}")
    a = np.array(arrivals[200:]) * 1e6          # after the connection has settled
    u = np.array(use[20:]) * 1e6
    print(f"transport (publish → arrival in the arm's process): {_fmt(a, ref)}")
    print(f"use (publish → the loop's read at {LOOP_HZ:g} Hz): {_fmt(u, ref)}")
    print(f"estimated clock offset {stats['clock_offset_ms']} ms (true 0), round trip "
          f"{stats['round_trip_ms']} ms; the arm side's one-way delay: {stats['delay']}")


if __name__ == "__main__":
    main()
