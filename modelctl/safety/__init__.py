"""The safety layer: no command that leaves it may put the arm into the table or itself.

One small class per rule (:mod:`.rules`), the sphere model of thesis §8.2
(:mod:`.spheres`, built by :mod:`.covering` from the URDF's collision primitives,
:mod:`.geometry`), its exact verification against the geometry (:mod:`.verify`,
:mod:`.enclosure`), the optional QP projection (:mod:`.projection`, :mod:`.solvers`) and
the :class:`~modelctl.safety.guard.SafetyGuard` that composes them.
"""
