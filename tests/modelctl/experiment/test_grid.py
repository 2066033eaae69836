"""--grid: syntax, Cartesian product, checks against the arm."""

from __future__ import annotations

import pytest

from modelctl.errors import ModelctlError
from modelctl.experiment.grid import check_point, parse_grid

S = ("ppc", "bpsc")


def test_no_grid_is_one_point_of_shipped_settings():
    (p,) = parse_grid([], S)
    assert p.index == 0 and p.label == "shipped settings" and p.strategy_params("bpsc") == {}
    assert check_point(p, S) is None


def test_the_product_of_the_axes_last_varying_fastest():
    points = parse_grid(["bpsc.max_speed=0.2,0.315", "qp=on,off"], S)
    assert [p.index for p in points] == [1, 2, 3, 4]
    assert [(p.get("bpsc.max_speed"), p.get("qp")) for p in points] == [
        (0.2, True), (0.2, False), (0.315, True), (0.315, False)]
    assert points[1].label == "bpsc.max_speed=0.2 qp=off"
    assert points[0].strategy_params("bpsc") == {"max_speed": 0.2}
    assert points[0].strategy_params("ppc") == {}


def test_vectors_skill_spread_rate_and_alpha():
    (p,) = parse_grid(["ppc.gains=2:-1:0:-1:-1"], S)
    assert p.strategy_params("ppc") == {"gains": [2.0, -1.0, 0.0, -1.0, -1.0]}
    assert check_point(p, S) is None
    (p,) = parse_grid(["skill.reaction_time=0.4"], S)
    assert p.skill_changes() == {"reaction_time": 0.4}
    (p,) = parse_grid(["alpha=0.1"], S)
    # one number: every smoothed joint (alpha < 1 as shipped); joint 3 passes through
    assert check_point(p, S) == (0.1, 0.1, 1.0, 0.1, 0.1)
    (p,) = parse_grid(["alpha=0.1:0.2:1:0.2:0.2"], S)
    assert check_point(p, S) == (0.1, 0.2, 1.0, 0.2, 0.2)


@pytest.mark.parametrize("spec, message", [
    ("qp", "KEY=V1,V2"),
    ("qp=maybe", "on or off"),
    ("damper=sometimes", "on or off"),
    ("feedback=2", "on or off"),
    ("rate=-5", "> 0"),
    ("alpha=1.5", r"\(0, 1\]"),
    ("hybrid.max_speed=0.2", "not among --strategies"),
    ("skill.cleverness=2", "no field 'cleverness'"),
    ("colour=red", "unknown key"),
    ("bpsc.max_speed=0.2,0.2", "repeated"),
    ("spread=-1", ">= 0"),
])
def test_bad_specs_are_one_line_errors(spec, message):
    with pytest.raises(ModelctlError, match=message) as e:
        parse_grid([spec], S)
    assert "\n" not in str(e.value)


def test_a_key_twice_and_a_bad_parameter_found_before_running():
    with pytest.raises(ModelctlError, match="given twice"):
        parse_grid(["qp=on", "qp=off"], S)
    (p,) = parse_grid(["bpsc.max_speed=-1"], S)
    with pytest.raises(ModelctlError, match="max_speed"):
        check_point(p, S)
    (p,) = parse_grid(["alpha=0.1:0.2"], S)
    with pytest.raises(ModelctlError, match="one alpha per joint"):
        check_point(p, S)


def test_damper_and_feedback_reach_the_session(monkeypatch):
    """Each point's damper and feedback go TrialSpec → SessionOptions → the built session's
    guard and force law (the session is built for real, then not run)."""
    import modelctl.loop.session as session_module
    from modelctl.experiment.simulate import plan_study, run_trial

    points = parse_grid(["damper=off,on", "feedback=off,on"], ("ppc",))
    specs = plan_study(1, ("ppc",), 0, points, 5.0)
    assert [(s.damper, s.feedback) for s in specs] == [
        (False, False), (False, True), (True, False), (True, True)]
    build, seen = session_module.build_session, []

    class BuiltError(Exception):
        pass

    def spy(opts):
        with build(opts) as session:
            p = session.loop.p
            seen.append((p.guard.damper is not None, "damper" in p.guard.verdict.rule_names,
                         p.feedback is not None, p.setup["feedback"], p.setup["damper"]))
        raise BuiltError

    monkeypatch.setattr(session_module, "build_session", spy)
    for spec in specs:
        with pytest.raises(BuiltError):
            run_trial(spec)
    assert seen == [(False, False, False, "off", False), (False, False, True, "on", False),
                    (True, True, False, "off", True), (True, True, True, "on", True)]
