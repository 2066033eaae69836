"""The scripted operator: a simulated person who performs the task of thesis §9.1 through
the master device, never touching the arm (every motion passes the strategy, the smoothing
and the safety guard, as a person's would)."""
