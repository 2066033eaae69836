"""Teleoperation over a network: the operator's station and the arm's, linked by Zenoh.

- :mod:`.messages` -- the reading and arm-state messages (versioned, binary, seq + times).
- :mod:`.link` -- endpoints, the Zenoh session, mutual TLS and the access control list.
- :mod:`.clock_sync` -- the clock offset (NTP-style) and the one-way delay and jitter.
- :mod:`.settings` -- hold / halt timeouts and the re-arm policy (defaults and why).
- :mod:`.master` -- :class:`ZenohMaster`, the network behind the Master seam (arm side).
- :mod:`.state` -- the arm side's watcher that publishes its state back (read-only).
- :mod:`.publisher` -- the operator's station: reads a master, publishes its readings.
- :mod:`.faults` -- fault injection between the stations (delay, jitter, loss, …).
- :mod:`.certs` -- a test certificate set (``modelctl certs``).

Zenoh is imported only when a session is opened.
"""
