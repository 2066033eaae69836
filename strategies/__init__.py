"""Command-strategy plugins (a later issue).

This package will hold the strategies of thesis §6 that turn a master reading into a slave
joint command: position-position (PPC, eq. 6.2-6.3), base-only position-speed (BPSC,
eq. 6.5) and a hybrid, plus the registry that finds third-party strategies through the
``modelctl.strategies`` entry-point group.
"""
