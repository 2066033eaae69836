"""Start-up of the ``modelctl`` command (issue 18): wall time of a whole process.

Each command runs as a fresh ``python -m modelctl ...`` subprocess (``sys.executable``, so
the interpreter and the installation of this run), its output discarded; every command is
run once to warm the file cache, then ``ROUNDS`` times, the commands interleaved round by
round; median, min and max wall seconds, each beside its ratio to the shared reference
(Pinocchio FK + frame Jacobian, timed in the same run). Two floors for comparison: the bare
interpreter (``python -c pass``) and the imports ``fk`` cannot avoid
(``import modelctl.model``: numpy and Pinocchio). A command that exits other than 0 stops
the bench. Which modules the commands import is tested, not timed:
``tests/modelctl/cli/test_startup.py``.
Run: ``python -m bench startup``.
"""

from __future__ import annotations

import statistics
import subprocess
import sys
import time

from bench.reference import ratio, reference_us

ROUNDS = 7

#: what is timed: a label and the arguments after the interpreter
COMMANDS: dict[str, list[str]] = {
    "python -c pass (the interpreter alone)": ["-c", "pass"],
    "python -c 'import modelctl.model' (numpy + Pinocchio)": ["-c", "import modelctl.model"],
    "modelctl --help": ["-m", "modelctl", "--help"],
    "modelctl fk --q 0 0 0 0 0": ["-m", "modelctl", "fk", "--q", "0", "0", "0", "0", "0"],
    "modelctl teleop --help": ["-m", "modelctl", "teleop", "--help"],
}


def _wall_s(args: list[str]) -> float:
    t0 = time.perf_counter()
    res = subprocess.run([sys.executable, *args], stdout=subprocess.DEVNULL,
                         stderr=subprocess.PIPE, text=True, check=False)
    elapsed = time.perf_counter() - t0
    if res.returncode != 0:
        raise SystemExit(f"bench startup: {' '.join(args)} exited {res.returncode}: "
                         f"{res.stderr.strip()}")
    return elapsed


def main() -> None:
    ref = reference_us()
    for args in COMMANDS.values():
        _wall_s(args)
    samples: dict[str, list[float]] = {name: [] for name in COMMANDS}
    for _ in range(ROUNDS):
        for name, args in COMMANDS.items():
            samples[name].append(_wall_s(args))
    print(f"reference (Pinocchio FK + frame Jacobian): {ref:.2f} µs")
    print(f"{ROUNDS} runs of each command, interleaved, after one warm-up run each")
    print("| command | median s | min s | max s | median / ref |")
    print("|---|---:|---:|---:|---:|")
    for name, v in samples.items():
        med = statistics.median(v)
        print(f"| {name} | {med:.3f} | {min(v):.3f} | {max(v):.3f} | "
              f"{ratio(med * 1e6, ref)} |")
