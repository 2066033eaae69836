"""The guard's verdict on one command: a small, machine-readable value, logged per cycle."""

from __future__ import annotations

import enum

import numpy as np


class Status(enum.StrEnum):
    """What the guard did with a command."""

    ACCEPTED = "accepted"                      # sent as commanded
    PROJECTED = "projected"                    # replaced by the closest safe configuration
    REJECTED_LIMIT = "rejected_limit"          # joint position limit: last safe q held
    REJECTED_VELOCITY = "rejected_velocity"    # too far in one cycle: last safe q held
    REJECTED_TABLE = "rejected_table"          # below the table top: last safe q held
    REJECTED_SELF_COLLISION = "rejected_self_collision"
    REJECTED_RULE = "rejected_rule"            # a user-added rule
    HELD_BAD_INPUT = "held_bad_input"          # NaN, infinite, wrong size, bad dt
    HELD_INFEASIBLE = "held_infeasible"        # the QP has no solution (e.g. outside a limit)
    HELD_UNSAFE_SOLUTION = "held_unsafe_solution"  # the QP's answer failed the exact check

    @property
    def sent_command(self) -> bool:
        """True when the configuration sent differs from the last safe one by design."""
        return self in (Status.ACCEPTED, Status.PROJECTED)


class Verdict:
    """Status, the deciding rule and part, and every rule's margin (m or rad).

    The guard reuses one Verdict per cycle (nothing is allocated in the loop); copy it
    with :meth:`as_dict` to keep it.
    """

    __slots__ = ("detail", "margins", "pair", "rule", "rule_names", "status")

    def __init__(self, rule_names: tuple[str, ...]) -> None:
        self.rule_names = rule_names
        self.margins = np.full(len(rule_names), np.nan)
        self.status = Status.HELD_BAD_INPUT
        self.rule: str | None = None
        self.detail = ""
        self.pair: str | None = None

    def reset(self) -> None:
        self.margins[:] = np.nan
        self.rule, self.detail, self.pair = None, "", None

    @property
    def ok(self) -> bool:
        return self.status.sent_command

    @property
    def message(self) -> str:
        text = self.status.value.replace("_", " ")
        if self.rule:
            text += f" by {self.rule}"
        if self.detail:
            text += f": {self.detail}"
        return text

    def margin(self, rule: str) -> float:
        return float(self.margins[self.rule_names.index(rule)])

    def as_dict(self) -> dict[str, object]:
        return {"status": self.status.value, "rule": self.rule, "pair": self.pair,
                "detail": self.detail,
                "margins": {n: (None if np.isnan(m) else float(m))
                            for n, m in zip(self.rule_names, self.margins, strict=True)}}
