"""Benchmarks, run by ``make bench`` (``python -m bench [NAME ...]``).

Each ``bench/bench_<name>.py`` module has a ``main() -> None`` that measures and prints its
figures; ``python -m bench`` runs them all, ``python -m bench kinematics`` runs one.
Record the figures, with the machine, command and date, in ``docs/performance.md``.
"""
