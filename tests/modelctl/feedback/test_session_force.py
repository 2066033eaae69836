"""A session with force feedback: what the master rendered, cycle by cycle, in the run log."""

from __future__ import annotations

import numpy as np
import pytest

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


def test_the_force_as_the_arm_feels_it_points_where_the_tip_goes_if_the_hand_gives_way(
        ) -> None:
    """``push`` (the 3D view's arrow, cycles.csv push_*): |F| along J_tip A J⁻¹ F, checked
    with Pinocchio's frame Jacobian and the Omni's closed-form Jacobian (eq. 3.13)."""
    from modelctl.kinematics.omni import jacobian
    from modelctl.model import position_jacobian

    seen = []
    with build_session(SessionOptions(run_dir=None, feedback=True, duration=2.5)) as s:
        loop = s.loop
        smap = loop.p.feedback.map

        def watch(lp) -> None:
            if np.linalg.norm(lp.push) > 0 and smap.ok:
                seen.append((lp.q_meas.copy(), lp.master_joints.copy(), lp.rendered.copy(),
                             lp.push.copy(), smap.A_arm.copy()))

        loop.p.watchers = (*loop.p.watchers, watch)
        s.run()
        model = loop.p.model
        tip = loop.tip_id
    assert len(seen) > 10
    ws = model.workspace()
    for q, theta, force, push, a_arm in seen:
        dq = a_arm @ np.linalg.solve(jacobian(theta[:3]), force)
        expect = position_jacobian(model, ws, q, tip) @ dq
        assert np.linalg.norm(push) == pytest.approx(np.linalg.norm(force), rel=1e-9)
        cos = push @ expect / (np.linalg.norm(push) * np.linalg.norm(expect))
        assert cos > 0.9999
