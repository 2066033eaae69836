"""In a real browser: ``modelctl view`` on a short run folder of the simulated loop, loaded in
headless Chromium (software WebGL). The page must report the robot and the scene loaded,
and the screenshot must show the arm (enough pixels of the arm's orange)."""

from __future__ import annotations

import io
import queue
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from tests.modelctl.conftest import free_port, listening_addresses
from tests.modelctl.view.chromium import Chromium, chromium_path

pytestmark = pytest.mark.skipif(
    chromium_path() is None,
    reason="no chromium on this machine (Debian: apt-get install chromium; .ci/run installs "
    "it); the browser test cannot run")

#: pixels of the arm's colour a rendered arm covers at the default camera (3000-3800 seen
#: in the 1024×640 window; 0 before the scene is drawn)
MIN_ARM_PIXELS = 1500


def arm_pixels(png: bytes) -> tuple[int, int]:
    """(pixels of the arm's orange hue in the 3D view, distinct colours) of a screenshot.

    Only the middle of the page counts: the page's notices (left, with an orange bar) and
    the control panel (right) are left out."""
    import matplotlib.image as mpimg

    full = mpimg.imread(io.BytesIO(png), format="png")[..., :3]
    w = full.shape[1]
    img = full[:, int(0.25 * w):int(0.68 * w)]
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    mx, mn = img.max(axis=2), img.min(axis=2)
    chroma = mx - mn
    with np.errstate(divide="ignore", invalid="ignore"):
        hue = np.where(chroma > 0, 60.0 * (g - b) / chroma, -1.0)
    orange = (mx == r) & (chroma > 0.2) & (hue >= 12.0) & (hue <= 50.0) & (r > 0.5)
    colours = len(np.unique((full * 255).astype(np.uint8).reshape(-1, 3), axis=0))
    return int(orange.sum()), colours


def _start_view(run: Path, port: int) -> tuple[subprocess.Popen[str], str]:
    proc = subprocess.Popen([sys.executable, "-m", "modelctl", "view", str(run), "--port",
                             str(port), "--at", "1.5", "--for", "300"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    lines: queue.Queue[str] = queue.Queue()
    threading.Thread(target=lambda: [lines.put(ln) for ln in proc.stdout],  # type: ignore[union-attr]
                     daemon=True).start()
    try:
        line = lines.get(timeout=120)
    except queue.Empty:
        proc.kill()
        raise AssertionError(f"modelctl view did not start: {proc.stderr.read()}") from None  # type: ignore[union-attr]
    return proc, line


def test_the_replay_renders_the_arm_in_chromium(short_run: Path, tmp_path: Path) -> None:
    port = free_port()
    proc, line = _start_view(short_run, port)
    try:
        assert f"http://127.0.0.1:{port}/" in line, line
        assert listening_addresses(port) == {"127.0.0.1"}         # loopback only
        with Chromium() as browser:
            browser.open(f"http://127.0.0.1:{port}/")
            end = time.monotonic() + 120
            text = ""
            while time.monotonic() < end:
                text = browser.text()
                if "Robot loaded: schunk_5dof" in text and "Scene loaded: 3 stations" in text:
                    break
                time.sleep(0.25)
            assert "Robot loaded: schunk_5dof" in text, text[-500:]
            assert "Scene loaded: 3 stations, 15 wires" in text
            assert "Connected" in text
            # the scene is drawn by WebGL once the messages arrive: wait for the arm
            pixels, colours = 0, 0
            while time.monotonic() < end:
                png = browser.screenshot()
                pixels, colours = arm_pixels(png)
                if pixels >= MIN_ARM_PIXELS:
                    break
                time.sleep(0.3)
            (tmp_path / "replay.png").write_bytes(png)
            assert colours > 100, f"blank page? {colours} colours ({tmp_path / 'replay.png'})"
            assert pixels >= MIN_ARM_PIXELS, f"{pixels} arm pixels ({tmp_path / 'replay.png'})"
            assert "cycle 151" in browser.text()                   # the --at time was shown
    finally:
        proc.terminate()
        proc.wait(20)
