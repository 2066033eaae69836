"""A session with force feedback: what the master rendered, cycle by cycle, in the run log."""

from __future__ import annotations

import numpy as np

from modelctl.loop.session import SessionOptions, build_session


def test_the_rendered_force_is_clamped_ramped_and_zero_while_released(tmp_path) -> None:
    with build_session(SessionOptions(run_dir=tmp_path, run_name="fb", feedback=True,
                                      duration=30.0)) as s:
        summary = s.run()
        settings = s.loop.p.feedback.settings
    assert summary["setup"]["feedback"] == "on"
    assert summary["feedback"]["cycles_with_force"] > 50
    data = np.genfromtxt(tmp_path / "fb" / "cycles.csv", delimiter=",", names=True,
                         dtype=None, encoding="utf-8")
    f = np.stack([data["force_x"], data["force_y"], data["force_z"]], axis=1)
    norm = np.linalg.norm(f, axis=1)
    assert norm.max() <= settings.max_force + 1e-6      # (the CSV keeps 10 digits)
    assert (norm[data["engaged"] == 0] == 0).all()      # released: nothing on the hand
    # no step up: a rise between two cycles is at most max_rate × period (a drop to zero
    # is allowed at once)
    rise = np.linalg.norm(np.diff(f, axis=0), axis=1)
    drop_to_zero = norm[1:] == 0
    assert (rise[~drop_to_zero] <= settings.max_rate * 0.01 + 1e-6).all()
