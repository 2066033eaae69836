"""Command strategies (thesis §6): master reading → slave joint command, as plugins.

- :mod:`strategies.ppc` -- position-position (eq. 6.2-6.3), clutched;
- :mod:`strategies.bpsc` -- base-only position-speed (eq. 6.5);
- :mod:`strategies.hybrid` -- hybrid PP / PS with manual or automatic switching ([4]);
- :mod:`strategies.registry` -- finds strategies through the ``modelctl.strategies``
  entry-point group (the three above and any other installed package's) and builds them
  from their ``[strategy.<name>]`` table of ``robot.teleop.toml``;
- helpers: :mod:`strategies.omni_input` (u of eq. 6.3), :mod:`strategies.speed` (the speed
  function of eq. 6.5), :mod:`strategies.master_speed` (filtered master speed),
  :mod:`strategies.params` (parameter reading).

Every strategy satisfies :class:`modelctl.seams.Strategy`. Design and gains:
``docs/strategies.md``.
"""
