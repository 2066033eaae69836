"""Safety rules: one small class per rule (Pink-style), composed by the guard.

Each rule says whether a configuration violates it, by how much (a signed margin), and
gives its linearisation around a configuration as inequalities G dq <= h (and/or box
bounds on dq) for the QP projection. Add a rule by subclassing :class:`Rule`.
"""

from modelctl.safety.rules.base import Rule
from modelctl.safety.rules.exact_pairs import ExactPairs
from modelctl.safety.rules.joint_limits import JointLimits
from modelctl.safety.rules.self_collision import SelfCollision
from modelctl.safety.rules.table import TableTop
from modelctl.safety.rules.velocity import VelocityLimits

__all__ = ["ExactPairs", "JointLimits", "Rule", "SelfCollision", "TableTop", "VelocityLimits"]
