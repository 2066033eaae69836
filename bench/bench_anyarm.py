"""Any arm (issue 21): fit, verification and guard check on the UR5, the Panda and the
shipped arm, in one run.

For each arm the URDF is copied to a temporary folder (the shipped arm with its ``.toml``);
then, as a user would run them, each in its own process (start-up included):

- ``modelctl spheres fit`` with the defaults (the shipped arm: ``--replace``, so the copy
  gets the fitted model whatever the hand-tuned one scores): wall time;
- ``modelctl verify-spheres --samples 10``, twice: the start-up before the proof cache
  has the URDF's proofs (cold: enclosure certificate and pruning proven) and after (warm;
  :mod:`modelctl.safety.proof_cache`, a temporary folder here);
- ``modelctl verify-spheres --samples 100000`` (warm): wall time, missed collisions,
  enclosure, false alarms;

and in this process ``guard.check`` without the QP on 2,000 configurations drawn inside
the joint limits, each call timed alone, the guards of all arms and of the shipped arm's
hand-tuned model (``urdf/schunk_5dof.toml`` as shipped) taking turns in blocks of 100
calls: median and 90th percentile, beside their ratio to the shipped arm's and to the
reference (one Pinocchio FK + frame Jacobian, :mod:`bench.reference`).

Targets (issue 21): UR5 and Panda 0 missed, enclosure certified, false alarms <= 5 %; the
shipped arm re-fitted <= 4 %; guard median <= 3x the shipped arm's; Panda fit <= 60 s;
verification <= 60 s on each arm.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from bench.reference import ratio, reference_us
from modelctl.config import load_config
from modelctl.model import RobotModel
from modelctl.resources import ARM_URDF, shipped_urdf
from modelctl.safety.guard import SafetyGuard

CHECKS = 2000
#: calls per turn of each guard
BLOCK = 100
VERIFY_SAMPLES = 100_000


def _cli(*args: str, cache: Path | None = None) -> tuple[float, dict]:
    """(wall s, JSON output) of ``modelctl ARGS --json`` in a new process (its proof cache
    in ``cache``)."""
    env = dict(os.environ)
    if cache is not None:
        env["MODELCTL_CACHE_DIR"] = str(cache)
    t0 = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "modelctl", *args, "--json"],
                          capture_output=True, text=True, check=False, env=env)
    elapsed = time.perf_counter() - t0
    if done.returncode not in (0, 1):
        raise RuntimeError(f"modelctl {' '.join(args)}: exit {done.returncode}: "
                           f"{done.stderr.strip()}")
    return elapsed, json.loads(done.stdout)


def _guard(urdf: Path, package_dirs: list[Path]) -> tuple[SafetyGuard, np.ndarray]:
    """The guard of the ``.toml`` beside ``urdf`` (no QP) and CHECKS configurations."""
    cfg = load_config(urdf, required=True)
    model = RobotModel.from_urdf(urdf, package_dirs, cfg.model.lock)
    guard = SafetyGuard.from_config(model, cfg, qp=False)
    Q = model.sample(np.random.default_rng(3), CHECKS)
    for q in Q[:50]:                              # warm: compiled code, caches
        guard.check(q, q, 0.01)
    return guard, Q


def guard_times_us(guards: dict[str, tuple[SafetyGuard, np.ndarray]]
                   ) -> dict[str, tuple[float, float]]:
    """(median, p90) µs of one ``guard.check`` per guard, each call timed alone; the guards
    take turns in blocks of BLOCK calls, so that the machine's changing load falls on all
    of them alike."""
    times = {name: np.empty(CHECKS) for name in guards}
    for start in range(0, CHECKS, BLOCK):
        for name, (guard, Q) in guards.items():
            for i in range(start, min(CHECKS, start + BLOCK)):
                t0 = time.perf_counter_ns()
                guard.check(Q[i], Q[i], 0.01)
                times[name][i] = (time.perf_counter_ns() - t0) / 1e3
    return {name: (float(np.median(t)), float(np.percentile(t, 90)))
            for name, t in times.items()}


def main() -> None:
    from tests.modelctl.anyarm.conftest import ARMS, share_dir
    ref = reference_us()
    print(f"reference (FK + frame Jacobian): {ref:.2f} µs")
    share = share_dir()
    shipped = shipped_urdf(ARM_URDF)
    rows, guards = [], {"shipped": _guard(shipped, [])}
    with tempfile.TemporaryDirectory() as tmp:
        cache = Path(tmp) / "cache"
        arms = [(name, share / "example-robot-data" / ARMS[name], []) for name in sorted(ARMS)]
        arms.append(("schunk_5dof (re-fit)", shipped, [shipped.with_suffix(".toml")]))
        for name, source, extra in arms:
            folder = Path(tmp) / name.split()[0]
            folder.mkdir()
            urdf = folder / source.name
            for f in (source, *extra):
                shutil.copy(f, folder / f.name)
            pkg = ["--package-dir", str(share)]
            t_fit, fit = _cli("spheres", "fit", "--urdf", str(urdf), *pkg,
                              *(["--replace"] if extra else []))
            verify = ("verify-spheres", "--urdf", str(urdf), *pkg, "--samples")
            t_cold, _ = _cli(*verify, "10", cache=cache)
            t_warm, _ = _cli(*verify, "10", cache=cache)
            t_ver, ver = _cli(*verify, str(VERIFY_SAMPLES), cache=cache)
            rows.append((name, t_fit, fit, t_cold, t_warm, t_ver, ver))
            guards[name] = _guard(urdf, [share])
        t_ship, ship = _cli("verify-spheres", "--urdf", str(shipped), "--samples",
                            str(VERIFY_SAMPLES), cache=cache)
        times = guard_times_us(guards)
    base, base_p90 = times["shipped"]
    print(f"shipped arm, hand-tuned model: guard.check (no QP) median {base:.1f} µs "
          f"({ratio(base, ref)}), p90 {base_p90:.1f} µs; verify 100k {t_ship:.1f} s, missed "
          f"{ship['missed_collisions']}, false alarms {100 * ship['false_alarm_rate']:.2f} %")
    print("| arm | fit (s) | exact pairs | verify start-up cold / warm (s) | verify 100k (s) "
          "| missed | enclosure | false alarms | guard median (µs) | vs shipped | p90 (µs) |")
    for name, t_fit, fit, t_cold, t_warm, t_ver, ver in rows:
        med, p90 = times[name]
        print(f"| {name} | {t_fit:.1f} | {len(fit['exact'])} | {t_cold:.1f} / {t_warm:.1f} "
              f"| {t_ver:.1f} | {ver['missed_collisions']} | "
              f"{'certified' if ver['enclosure_ok'] else 'NOT certified'} | "
              f"{100 * ver['false_alarm_rate']:.2f} % | {med:.1f} ({ratio(med, ref)}) | "
              f"{med / base:.2f}× | {p90:.1f} |")
