"""How a (simulated) person operates: reaction time, speed, aim, tremor, patience."""

from __future__ import annotations

from dataclasses import dataclass, fields, replace

import numpy as np


@dataclass(frozen=True)
class OperatorSkill:
    """Parameters of the scripted operator (SI units).

    The defaults describe an attentive novice after a demonstration (thesis §9.1: no
    training, a brief demonstration): a visual reaction time of 0.2 s (the classic simple
    reaction time; Welford 1980 reports 0.19–0.25 s), hand speeds well below the Omni's
    reach per second, an aim error of a few millimetres at the cutter and a physiological
    tremor of about 1 mrad at the stylus joints.
    """

    #: delay between the arm moving and the operator seeing it, s
    reaction_time: float = 0.20
    #: proportional gain from the seen error to the wanted cutter velocity, 1/s
    gain: float = 1.0
    #: fastest cutter velocity the operator asks for, m/s
    max_cutter_speed: float = 0.10
    #: fastest stylus joint speed, rad/s
    max_joint_speed: float = 0.8
    #: standard deviation of the aim offset drawn for each attempt at a wire, m
    aim_error: float = 0.002
    #: standard deviation of the hand tremor at the stylus joints, rad (low-passed)
    tremor: float = 0.001
    #: the cutter must look this close to the aim point before the operator cuts, m
    precision: float = 0.005
    #: ... and this still (seen speed), m/s, for :attr:`dwell` s
    stillness: float = 0.01
    dwell: float = 0.3
    #: time the operator spends on one station before moving on (forfeiting it), s
    patience: float = 90.0
    #: attempts at a wire before moving on
    attempts: int = 4
    #: stylus step of the familiarisation probes, rad (per armature joint)
    probe: float = 0.2
    #: how long each probe is held, s
    probe_hold: float = 2.5
    #: distance of the approach point from the wire along the station normal, m
    standoff: float = 0.06
    #: the grasp on the stylus (:class:`~modelctl.operator.hand.CompliantHand`: what the
    #: rendered force does to it): stiffness N/m, damping N·s/m, effective mass kg, and the
    #: force at which the person, after their reaction time, stops pushing against it, N.
    #: Not varied between people (:meth:`varied`), so a study draws the same people as
    #: before these fields existed.
    hand_stiffness: float = 300.0
    hand_damping: float = 8.0
    hand_mass: float = 0.2
    hand_hold: float = 2.0

    def varied(self, rng: np.random.Generator, spread: float = 0.2) -> OperatorSkill:
        """A person drawn around this one: each positive parameter scaled by a log-normal
        factor of relative spread ``spread`` (for simulated studies)."""
        changes = {}
        for f in fields(self):
            if f.name in ("attempts",) or f.name.startswith("hand_"):
                continue
            value = getattr(self, f.name)
            changes[f.name] = float(value * np.exp(rng.normal(0.0, spread)))
        return replace(self, **changes)
