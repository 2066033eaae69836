"""Kinematics: the thesis's closed forms (:mod:`.schunk`, :mod:`.omni`), a vectorised
model-based forward kinematics for any URDF chain (:mod:`.chain`), and the
cross-validation of the two (:mod:`.crossval`)."""
