"""Force feedback on the master (issue 19): the operator feels the guard before it stops
the arm.

- :mod:`.settings`: the ``[feedback]`` section of the teleoperation settings;
- :mod:`.mapping`: how the arm's joints answer the master's (the strategy's
  ``master_jacobian``) and how the stylus tip answers the Omni's armature (eq. 3.13);
- :mod:`.proxy`: a spring force for what the guard changed;
- :mod:`.fixtures`: repulsive forces that rise as a rule's margin nears its threshold,
  along the direction that grows the margin;
- :mod:`.law`: the force of one cycle, from both.

What the device renders is decided by the device layer (``hardware.masters.force``).
"""
