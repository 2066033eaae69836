"""The 3D view of a session in the browser (viser): live (``modelctl teleop --view``) and
replayed from a run folder (``modelctl view RUN_DIR``). Read-only: nothing in the page
reaches the loop, the guard or the strategy."""
