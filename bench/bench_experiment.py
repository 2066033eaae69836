"""Throughput of simulated studies (``modelctl experiment``): trials per second in this
process, over 2 spawned worker processes, and on a Ray cluster started locally.

The workload: 3 participants × 2 strategies (6 trials) with a cap of 30 s of simulated time
each (the fastest full trials take about 60 s, so every trial runs to the cap and the work
is the same in each run). Each figure includes everything a
user waits for: starting the workers (spawned processes import modelctl; Ray starts its
cluster) and building every session. The study files of all backends are compared byte for
byte (the same seed must give the same file). Beside each figure: the wall time per trial
as a multiple of the reference (Pinocchio FK + frame Jacobian) timed in the same run.

One trial is run in this process first (its compile and import costs reported apart), then
the local backends are timed in :data:`ROUNDS` interleaved rounds (the machine's load
varies between them): the table gives each backend's best round and, in brackets, its
worst; Ray, whose cluster start dominates, is timed once.
"""

from __future__ import annotations

import importlib.util
import os
import tempfile
import time
from pathlib import Path

from bench.reference import reference_us
from modelctl.experiment.grid import parse_grid
from modelctl.experiment.runner import run_trials
from modelctl.experiment.simulate import plan_study
from modelctl.experiment.simulated import collect, write_outputs

PARTICIPANTS = 3
STRATEGIES = ("ppc", "bpsc")
CAP = 30.0
SEED = 11
ROUNDS = 2


def _run(folder: Path, name: str, **backend: object) -> tuple[float, float, bytes]:
    points = parse_grid([], STRATEGIES)
    specs = plan_study(PARTICIPANTS, STRATEGIES, SEED, points, CAP)
    t0 = time.perf_counter()
    results = run_trials(specs, **backend)  # type: ignore[arg-type]
    wall = time.perf_counter() - t0
    out = folder / f"{name}.csv"
    write_outputs(collect(results, points, [out]), None, STRATEGIES)
    sim = sum(r.trial.time_s for r in results if r.trial is not None)
    return wall, sim, out.read_bytes()


def main() -> None:
    ref = reference_us()
    print(f"reference (Pinocchio FK + frame Jacobian): {ref:.2f} µs; cpus: {os.cpu_count()}")
    n = PARTICIPANTS * len(STRATEGIES)
    print(f"workload: {n} trials, {CAP:g} s of simulated time each (100 Hz loop, simulated "
          "arm on the virtual CAN bus, bus monitor on)")
    print("| backend | wall s | trials/s | simulated s per wall s | wall per trial | "
          "ratio (per trial / ref) | speed-up vs 1 | same file |")
    print("|---|---:|---:|---:|---:|---:|---:|---|")
    backends: list[tuple[str, dict[str, object]]] = [
        ("1 process (in this one)", {"workers": 1}),
        ("2 worker processes (spawn)", {"workers": 2}),
    ]
    if importlib.util.find_spec("ray") is not None:
        backends.append(("Ray, local cluster of 2 CPUs (incl. start)",
                         {"ray": "local", "workers": 2}))
    else:
        print("(Ray not installed: pip install -e '.[ray]'; its row is skipped)")
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        points = parse_grid([], STRATEGIES)
        warm = plan_study(1, STRATEGIES[:1], SEED, points, CAP)
        t0 = time.perf_counter()
        run_trials(warm)
        first = time.perf_counter() - t0
        walls: dict[str, list[float]] = {label: [] for label, _ in backends}
        files: dict[str, bytes] = {}
        sims: dict[str, float] = {}
        for r in range(ROUNDS):
            for k, (label, backend) in enumerate(backends):
                if "ray" in backend and r > 0:
                    continue
                wall, sim, data = _run(folder, f"r{r}b{k}", **backend)
                walls[label].append(wall)
                sims[label] = sim
                if files.setdefault(label, data) != data:
                    files[label] = b"differs between rounds"
        base_label = backends[0][0]
        base = min(walls[base_label])
        for label, _ in backends:
            wall = min(walls[label])
            worst = f" ({max(walls[label]):.1f})" if len(walls[label]) > 1 else ""
            print(f"| {label} | {wall:.1f}{worst} | {n / wall:.3f} | {sims[label] / wall:.2f} | "
                  f"{wall / n:.2f} s | {wall / n * 1e6 / ref:.2e} | {base / wall:.2f}× | "
                  f"{'yes' if files[label] == files[base_label] else 'NO'} |")
    print(f"first trial in this process (imports, compiled kernels from the cache): "
          f"{first:.1f} s, not in the table")
