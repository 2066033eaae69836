"""``python -m hardware.loopcan CHANNEL [BITRATE|ideal]``: a bare loopcan wire in its own
process, for programs of this machine that talk CAN to each other (and benchmarks)."""

from __future__ import annotations

from collections.abc import Sequence

from .wire import Wire


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m hardware.loopcan CHANNEL [BITRATE|ideal]``: serve a bare wire (no
    local node) until interrupted; every process of this machine may open a handle on it."""
    import signal
    import sys

    args = list(sys.argv[1:] if argv is None else argv)
    if not 1 <= len(args) <= 2:
        print("usage: python -m hardware.loopcan CHANNEL [BITRATE|ideal]", file=sys.stderr)
        return 2
    rate = None if len(args) == 2 and args[1] == "ideal" else int(args[1]) if len(args) == 2 \
        else 1_000_000
    try:
        wire = Wire(args[0], rate)
    except (OSError, ValueError) as exc:
        print(f"loopcan wire: {exc}", file=sys.stderr)
        return 2
    signal.signal(signal.SIGTERM, lambda *_: wire.stop())
    print(f"ready {args[0]}", flush=True)
    try:
        wire.serve()
    except KeyboardInterrupt:
        pass
    finally:
        wire.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
