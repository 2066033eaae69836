"""The live view's cost to the loop: ``modelctl teleop --view`` against no view.

The same simulated session (scripted operator, ppc, simulated arm; 10 s of loop time,
1000 cycles at 100 Hz) runs alternately without and with the live view (its process
started, and, where Debian's chromium exists, a headless browser connected so that the
view really draws and sends). Printed per variant: the median of the loop's own
``cycle_compute_us`` (master read to command handed to the bus), the wall time per cycle
(the whole cycle: arm, task, log, watchers), and the watcher's own cost per call,
beside their ratio to the reference (Pinocchio FK + frame Jacobian). A paced session
(``--realtime``, 3 × 5 s each way, browser attached) is measured too: there the loop
sleeps between cycles, as on the real arm.
"""

from __future__ import annotations

import shutil
import subprocess
import tempfile
import time

import numpy as np

from bench.reference import reference_us
from modelctl.loop.session import SessionOptions, build_session
from modelctl.view.live import LiveView

PORT = 8097
REPEATS = 5


def _browser(url: str) -> subprocess.Popen[bytes] | None:
    exe = shutil.which("chromium")
    if exe is None:
        return None
    profile = tempfile.mkdtemp(prefix="bench-view-")
    return subprocess.Popen([exe, "--headless", "--no-sandbox", "--disable-gpu",
                             "--no-first-run", "--disable-background-networking",
                             f"--user-data-dir={profile}", "--window-size=1280,800", url],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def _run(view: bool, duration: float, realtime: bool = False, browse: bool = True
         ) -> dict[str, float]:
    opts = SessionOptions(duration=duration, run_dir=None, realtime=realtime)
    with build_session(opts) as session:
        if not view:
            s = session.run()
            return {"compute": s["cycle_compute_us"]["median"],
                    "wall": s["wall_s"] / s["cycles"] * 1e6, "watch": float("nan"),
                    "jitter": s["period_jitter_us"]["median"], "misses": s["deadline_misses"]}
        with LiveView.start(session, port=PORT, stream=None) as live:
            browser = _browser(live.url) if browse else None
            try:
                time.sleep(6.0 if browser is not None else 0.5)   # page loaded, drawing
                feed = live.feed
                calls: list[float] = []

                def timed(loop: object) -> None:
                    t0 = time.perf_counter_ns()
                    feed(loop)
                    calls.append(time.perf_counter_ns() - t0)

                session.loop.p.watchers = (timed,)
                s = session.run()
            finally:
                if browser is not None:
                    browser.terminate()
                    browser.wait(10)
        return {"compute": s["cycle_compute_us"]["median"],
                "wall": s["wall_s"] / s["cycles"] * 1e6,
                "watch": float(np.median(calls)) / 1e3, "watch_p99":
                float(np.percentile(calls, 99)) / 1e3, "writes": feed.mailbox.writes,
                "cycles": s["cycles"], "jitter": s["period_jitter_us"]["median"],
                "misses": s["deadline_misses"]}


def _with_ref(view: bool, browse: bool = True) -> dict[str, float]:
    """One session, its figures divided by a reference timed just before it (the
    machine's speed drifts between runs)."""
    ref = reference_us(calls=500, blocks=5)
    r = _run(view, 10.0, browse=browse)
    r["ref"] = ref
    r["compute_r"] = r["compute"] / ref
    r["wall_r"] = r["wall"] / ref
    return r


def main() -> None:
    ref = reference_us()
    print(f"reference (FK + frame Jacobian): {ref:.2f} µs")
    print(f"browser attached: {'yes (headless chromium)' if shutil.which('chromium') else 'no'}")
    names = ("no view", "--view", "--view, no browser")
    rows: dict[str, list[dict[str, float]]] = {k: [] for k in names}
    for _ in range(REPEATS):                       # interleaved, so drift hits all alike
        rows["no view"].append(_with_ref(False))
        rows["--view"].append(_with_ref(True))
        rows["--view, no browser"].append(_with_ref(True, browse=False))
    med = {k: {m: float(np.median([r[m] for r in v]))
               for m in ("compute", "wall", "compute_r", "wall_r")} for k, v in rows.items()}
    for k in names:
        v = med[k]
        print(f"simulated, {k:18s}: cycle compute median {v['compute']:7.1f} µs "
              f"({v['compute_r']:.1f}× ref), wall per cycle {v['wall']:7.1f} µs "
              f"({v['wall_r']:.0f}× ref)")
    w = rows["--view"]
    print(f"watcher per call: median {np.median([r['watch'] for r in w]):.2f} µs, p99 "
          f"{np.median([r['watch_p99'] for r in w]):.2f} µs; published "
          f"{sum(r['writes'] for r in w):.0f} of {sum(r['cycles'] for r in w):.0f} cycles")
    base = med["no view"]
    for k in names[1:]:
        v = med[k]
        print(f"{k} vs no view (ratios to ref): compute "
              f"{(v['compute_r'] / base['compute_r'] - 1) * 100:+.1f} %, wall per cycle "
              f"{(v['wall_r'] / base['wall_r'] - 1) * 100:+.1f} % (target: within 10 %)")
    paced: dict[str, list[dict[str, float]]] = {"no view": [], "--view": []}
    for _ in range(3):
        for k in paced:
            ref_k = reference_us(calls=500, blocks=5)
            r = _run(k == "--view", 5.0, realtime=True)
            r["compute_r"] = r["compute"] / ref_k
            paced[k].append(r)
    for k, v in paced.items():
        print(f"paced (realtime, 5 s x 3), {k:7s}: compute median "
              f"{np.median([r['compute'] for r in v]):.1f} µs "
              f"({np.median([r['compute_r'] for r in v]):.1f}× ref), deadline misses "
              f"{sum(r['misses'] for r in v)}")
    c = (np.median([r["compute_r"] for r in paced["--view"]])
         / np.median([r["compute_r"] for r in paced["no view"]]) - 1)
    print(f"paced --view vs no view (ratios to ref): compute {c * 100:+.1f} % "
          "(target: within 10 %)")

if __name__ == "__main__":
    main()
