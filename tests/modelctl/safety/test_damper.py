"""The velocity damper: the same bound in its step and velocity forms, never a distance
shrinking faster than its bound (judged exactly), never a motion that grows every distance
slowed, the step scaled without the QP, the guard as it was with the damper off."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from modelctl.config import load_config
from modelctl.errors import ConfigError
from modelctl.safety.guard import SafetyGuard
from modelctl.safety.rules.damper import VelocityDamper
from modelctl.safety.state import SafetyState
from modelctl.safety.verdict import Status
from tests.modelctl.safety.test_rules import Wall

DT = 0.01
#: the cutter tip low over the table, the wrist bent: table, pair and wall distances near
LOW = np.array([0.0, -0.9, 1.2, 0.5, 0.0])


def guards(arm, arm_config, qp, wall=None):
    extra = [] if wall is None else [wall]
    return (SafetyGuard.from_config(arm, arm_config, qp=qp, extra_rules=extra, damper=True),
            SafetyGuard.from_config(arm, arm_config, qp=qp, extra_rules=extra))


def cutter(arm_config):
    return len(arm_config.safety.table.points) - 1        # points: tcp, cutter_tip


def probe_for(arm, arm_config, spheres):
    """A state of the test's own: the distances judged apart from the guard's states."""
    return SafetyState(arm, spheres, tuple(arm.frame_id(n)
                                           for n in arm_config.safety.table.points))


def distances(damper: VelocityDamper, state: SafetyState, q: np.ndarray) -> np.ndarray:
    return damper.distances(state.evaluate(q, q, DT), np.zeros(damper.size)).copy()


def test_off_by_default_and_then_the_guard_is_as_it_was(arm, arm_config):
    assert arm_config.safety.damper.enabled is False
    plain = SafetyGuard.from_config(arm, arm_config, qp=False)
    assert plain.damper is None and "damper" not in plain.verdict.rule_names
    on, off = guards(arm, arm_config, qp=False)
    assert on.verdict.rule_names == (*off.verdict.rule_names, "damper")
    assert isinstance(on.rules[-1], VelocityDamper) and on.damper is on.rules[-1]


def test_the_step_form_is_the_velocity_form_times_dt(arm, arm_config):
    g, _ = guards(arm, arm_config, qp=True)
    damper = g.damper
    state = g.prev
    rows = {}
    for dt in (0.002, 0.004, 0.01, 0.02):
        state.evaluate(LOW, LOW, dt)
        G, h = np.zeros((damper.rows, arm.nv)), np.zeros(damper.rows)
        damper.linearize(state, G, h, 0.0)
        rows[dt] = (G.copy(), h.copy())
        d = damper.distances(state)
        near = np.sort(d[d < damper.influence])[: damper.rows]
        assert len(near) >= 3
        # h is the velocity form's bound on the approach speed, γ (d − d_s), times dt
        assert np.allclose(h[: len(near)], damper.speed_bounds(near) * dt, rtol=1e-12)
        assert np.allclose(h[: len(near)] / dt, damper.gain * (near - damper.security))
    G0, h0 = rows[0.01]
    for dt, (G, h) in rows.items():
        assert np.array_equal(G, G0)                      # the same approach directions ...
        used = np.any(G != 0, axis=1)
        # ... the same allowed approach speed, whatever the cycle time
        assert np.allclose(h[used] / dt, h0[used] / 0.01, rtol=1e-12)


def test_the_rows_are_the_gradients_of_the_distances(arm, arm_config):
    """−G · dq is the first-order change of the nearest distances (finite differences)."""
    g, _ = guards(arm, arm_config, qp=True, wall=Wall(0.1, cutter(arm_config)))
    damper, state = g.damper, g.prev
    state.evaluate(LOW, LOW, DT)
    G, h = np.zeros((damper.rows, arm.nv)), np.zeros(damper.rows)
    damper.linearize(state, G, h, 0.0)
    d0 = damper.distances(state).copy()
    chosen = np.argsort(d0, kind="stable")[: damper.rows]
    chosen = chosen[d0[chosen] < damper.influence]
    probe = probe_for(arm, arm_config, g.spheres)
    for k in range(arm.nv):
        step = np.zeros(arm.nv)
        step[k] = 1e-6
        d1 = distances(damper, probe, LOW + step)
        fd = (d1[chosen] - d0[chosen]) / 1e-6
        assert np.allclose(-G[: len(chosen), k], fd, atol=1e-4)


@pytest.mark.parametrize("qp", [False, True], ids=["scaled", "qp"])
def test_no_distance_shrinks_faster_than_its_bound(arm, arm_config, qp):
    wall = Wall(0.12, cutter(arm_config))
    g, _ = guards(arm, arm_config, qp=qp, wall=wall)
    damper = g.damper
    probe = probe_for(arm, arm_config, g.spheres)
    rng = np.random.default_rng(3)
    vmax = np.asarray(arm.velocity_limit) * DT
    slowed = 0
    for trial in range(60):
        q = LOW + rng.uniform(-0.15, 0.15, arm.nv)
        if not g.check(q, q, DT).ok:
            continue
        for _ in range(15):                    # a random walk of full-speed steps
            cmd = q + rng.uniform(-1.0, 1.0, arm.nv) * vmax
            before = distances(damper, probe, q)
            out, v = g.filter(q, cmd, DT)
            after = distances(damper, probe, out)
            near = before < damper.influence
            bound = damper.gain * DT * np.maximum(before - damper.security, 0.0)
            assert np.all((after - before)[near] >= -bound[near] - 1e-12), (trial, v.status)
            slowed += v.status is Status.PROJECTED
            q = out.copy()
    assert slowed > 10                         # the damper did act


@pytest.fixture(scope="module")
def damped(arm, arm_config):
    """Guards with the damper and a wall near the cutter, QP off and on, and a probe state
    of their own (the distances judged independently of the guard's states)."""
    wall = Wall(0.12, cutter(arm_config))
    made = {qp: guards(arm, arm_config, qp=qp, wall=wall)[0] for qp in (False, True)}
    probe = probe_for(arm, arm_config, made[False].spheres)
    return made, probe


joint_step = st.lists(st.floats(-1.0, 1.0), min_size=5, max_size=5)


@settings(max_examples=40, deadline=None)
@given(offset=st.lists(st.floats(-0.15, 0.15), min_size=5, max_size=5), step=joint_step,
       qp=st.booleans())
def test_any_step_the_guard_sends_keeps_every_bound(arm, damped, offset, step, qp):
    made, probe = damped
    g = made[qp]
    damper = g.damper
    q = LOW + np.array(offset)
    if not g.check(q, q, DT).ok:
        return
    cmd = q + np.array(step) * np.asarray(arm.velocity_limit) * DT
    before = distances(damper, probe, q)
    out, v = g.filter(q, cmd, DT)
    after = distances(damper, probe, out)
    near = before < damper.influence
    bound = damper.gain * DT * np.maximum(before - damper.security, 0.0)
    assert np.all((after - before)[near] >= -bound[near] - 1e-12), v.status
    if np.all(distances(damper, probe, cmd) >= before):        # grows every distance:
        plain_ok = all(r.margin(probe.evaluate(cmd, q, DT)) >= 0.0       # not slowed
                       for r in g.rules if r is not damper)
        if plain_ok:
            assert v.status is Status.ACCEPTED and np.array_equal(out, cmd)


def test_a_motion_that_grows_every_distance_is_not_slowed(arm, arm_config):
    g, _ = guards(arm, arm_config, qp=False, wall=Wall(0.12, cutter(arm_config)))
    damper = g.damper
    probe = probe_for(arm, arm_config, g.spheres)
    rng = np.random.default_rng(5)
    vmax = np.asarray(arm.velocity_limit) * DT
    growing = 0
    for _ in range(400):
        q = LOW + rng.uniform(-0.15, 0.15, arm.nv)
        cmd = q + rng.uniform(-1.0, 1.0, arm.nv) * vmax
        before, after = distances(damper, probe, q), distances(damper, probe, cmd)
        if not np.all(after >= before) or not np.any(before < damper.influence):
            continue
        plain = SafetyGuard.from_config(arm, arm_config, qp=False,
                                        extra_rules=[Wall(0.12, cutter(arm_config))])
        expected = plain.check(q, cmd, DT).status
        out, v = g.filter(q, cmd, DT)
        assert v.status == expected                   # what the other rules say, no more
        if expected is Status.ACCEPTED:
            assert np.array_equal(out, cmd)
            growing += 1
    assert growing >= 3
    # and one built for it: the tip low over the table, lifted straight up by the shoulder
    up = LOW + np.array([0.0, -0.8 * vmax[1], 0.0, 0.0, 0.0])
    before, after = distances(damper, probe, LOW), distances(damper, probe, up)
    near = before < damper.influence
    assert near.any() and np.all(after[near] > before[near])


def test_without_the_qp_a_too_fast_approach_is_scaled_not_held(arm, arm_config):
    c = cutter(arm_config)
    g, _ = guards(arm, arm_config, qp=False, wall=Wall(0.2, c))
    q = np.array([0.0, -0.9, 1.2, 0.3, 0.0])
    step = np.array([0.004, 0.0, 0.0, 0.0, 0.0])        # the base turns the tip to the wall
    ys, scaled = [], 0
    for _ in range(150):
        out, v = g.filter(q, q + step, DT)
        assert v.ok, v.message
        if v.status is Status.PROJECTED:
            assert v.rule == "damper" and "scaled" in v.detail
            frac = (out[0] - q[0]) / step[0]
            assert 0.0 < frac < 1.0 and np.allclose(out - q, frac * step)   # along the step
            scaled += 1
        q = out.copy()
        ys.append(float(g.state.evaluate(q, q, DT).table_points[c, 1]))
    assert scaled > 20
    gaps = 0.2 - np.array(ys)
    assert gaps[-1] > 0.0 and gaps[-1] < 0.01          # close to the wall, never at it
    speeds = -np.diff(gaps) / DT
    near = gaps[:-1] < 0.01
    assert np.all(speeds[near] <= g.damper.gain * gaps[:-1][near] * 1.01)   # slowing


def test_with_the_qp_the_arm_slows_and_slides_along_the_wall(arm, arm_config):
    c = cutter(arm_config)
    g, plain = guards(arm, arm_config, qp=True, wall=Wall(0.2, c))
    # toward the wall and up at once: the damper holds back only the part toward it
    step = np.array([0.004, -0.002, 0.0, 0.0, 0.0])
    tips = {}
    for name, guard in (("damper", g), ("plain", plain)):
        q = np.array([0.0, -0.9, 1.2, 0.3, 0.0])
        for _ in range(150):
            out, v = guard.filter(q, q + step, DT)
            assert v.ok
            q = out.copy()
        tips[name] = guard.state.evaluate(q, q, DT).table_points[c].copy()
    assert tips["damper"][1] < 0.2 and tips["plain"][1] <= 0.2 + 1e-9
    # the lift (z) went on as without the damper
    assert tips["damper"][2] == pytest.approx(tips["plain"][2], abs=0.01)


@pytest.mark.parametrize("extra, fragment", [
    ("[damper]\nenabled = 'yes'\n", "must be true or false"),
    ("[damper]\ngain = 0\n", "[damper] gain"),
    ("[damper]\ninfluence = -0.1\n", "[damper] influence"),
    ("[damper]\nsecurity = 0.1\ninfluence = 0.05\n", "must be less than influence"),
    ("[damper]\nrows = 0\n", "[damper] rows"),
    ("[damper]\nspeed = 1\n", "unknown key"),
])
def test_bad_damper_settings_are_one_line(tmp_path, urdf_dir, extra, fragment):
    import shutil

    urdf = tmp_path / "arm.urdf"
    shutil.copy(urdf_dir / "schunk_5dof.urdf", urdf)
    (tmp_path / "arm.toml").write_text(extra)
    with pytest.raises(ConfigError) as info:
        load_config(urdf)
    assert fragment in str(info.value) and "\n" not in str(info.value)
    assert "arm.toml" in str(info.value)


def test_the_damper_from_the_toml(tmp_path, urdf_dir, arm):
    import shutil

    shutil.copy(urdf_dir / "schunk_5dof.urdf", tmp_path / "arm.urdf")
    text = (urdf_dir / "schunk_5dof.toml").read_text()
    (tmp_path / "arm.toml").write_text(text.replace("enabled = false", "enabled = true\n"
                                                    "# (test)").replace("gain = 10.0",
                                                                        "gain = 4.0"))
    config = load_config(tmp_path / "arm.urdf")
    g = SafetyGuard.from_config(arm, config)
    assert g.damper is not None and g.damper.gain == 4.0
    assert SafetyGuard.from_config(arm, config, damper=False).damper is None
