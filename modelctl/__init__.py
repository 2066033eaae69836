"""modelctl: safe, model-based teleoperation of serial robot arms.

The core package: the URDF-driven model (:mod:`modelctl.model`), the thesis's closed-form
kinematics (:mod:`modelctl.kinematics`), the configuration beside the URDF
(:mod:`modelctl.config`) and the ``modelctl`` command line (:mod:`modelctl.cli`).
"""

__version__ = "0.1.0"
