"""``JointMap``: the map between a model's joint values and an arm's module positions.

Per joint a sign (+1 or −1) and a zero offset (rad, or m for a linear joint)::

    module = sign · (q − offset)        q = offset + sign · module

It is generic (any serial arm whose drives report positions in their own coordinates) and
is applied at one seam only, the Arm adapter: commands on the way out, measured positions on
the way in. The loop, the guard, the logs and the strategies see model joint values only.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np


class JointMap:
    """Signs and zero offsets of ``n`` joints (see the module docstring). Immutable."""

    __slots__ = ("_offset", "_sign", "n")

    def __init__(self, signs: Sequence[int], offsets: Sequence[float] | None = None) -> None:
        signs = list(signs)
        if offsets is None:
            offsets = [0.0] * len(signs)
        offsets = list(offsets)
        if not signs:
            raise ValueError("a joint map needs at least one joint")
        if len(offsets) != len(signs):
            raise ValueError(f"{len(signs)} signs but {len(offsets)} offsets: give one per joint")
        for i, s in enumerate(signs):
            if s not in (1, -1) or isinstance(s, bool):
                raise ValueError(f"joint {i + 1}: sign {s!r} must be +1 or -1")
        for i, o in enumerate(offsets):
            if isinstance(o, bool) or not isinstance(o, int | float) or not math.isfinite(o):
                raise ValueError(f"joint {i + 1}: offset {o!r} must be a finite number")
        self.n = len(signs)
        self._sign = np.array(signs, dtype=float)
        self._offset = np.array(offsets, dtype=float)
        self._sign.setflags(write=False)
        self._offset.setflags(write=False)

    @classmethod
    def identity(cls, n: int) -> JointMap:
        """Every sign +1, every offset 0 (the simulated arm's default)."""
        return cls([1] * n, [0.0] * n)

    @property
    def signs(self) -> tuple[int, ...]:
        return tuple(int(s) for s in self._sign)

    @property
    def offsets(self) -> tuple[float, ...]:
        return tuple(float(o) for o in self._offset)

    @property
    def is_identity(self) -> bool:
        return bool(np.all(self._sign == 1.0) and np.all(self._offset == 0.0))

    def with_sign(self, joint: int, sign: int) -> JointMap:
        """A copy with joint ``joint`` (0-based) given ``sign``."""
        signs = list(self.signs)
        signs[joint] = sign
        return JointMap(signs, self.offsets)

    def to_module(self, q: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """Module positions of the model configuration ``q`` (shape (n,)); ``out`` is
        filled in place when given (no allocation)."""
        if out is None:
            out = np.empty(self.n)
        np.subtract(q, self._offset, out=out)
        np.multiply(out, self._sign, out=out)
        return out

    def to_model(self, module: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """Model joint values of the module positions ``module`` (shape (n,))."""
        if out is None:
            out = np.empty(self.n)
        np.multiply(module, self._sign, out=out)
        np.add(out, self._offset, out=out)
        return out

    def joint_to_module(self, joint: int, q: float) -> float:
        return float(self._sign[joint] * (q - self._offset[joint]))

    def joint_to_model(self, joint: int, module: float) -> float:
        return float(self._offset[joint] + self._sign[joint] * module)

    def range_to_module(self, joint: int, lo: float, hi: float) -> tuple[float, float]:
        """The model interval [lo, hi] of ``joint`` in module coordinates (ordered)."""
        a, b = self.joint_to_module(joint, lo), self.joint_to_module(joint, hi)
        return (a, b) if a <= b else (b, a)

    def range_to_model(self, joint: int, lo: float, hi: float) -> tuple[float, float]:
        """The module interval [lo, hi] of ``joint`` in model coordinates (ordered)."""
        a, b = self.joint_to_model(joint, lo), self.joint_to_model(joint, hi)
        return (a, b) if a <= b else (b, a)

    def __eq__(self, other: object) -> bool:
        return isinstance(other, JointMap) and self.signs == other.signs \
            and self.offsets == other.offsets

    def __hash__(self) -> int:
        return hash((self.signs, self.offsets))

    def __repr__(self) -> str:
        return f"JointMap(signs={list(self.signs)}, offsets={list(self.offsets)})"
