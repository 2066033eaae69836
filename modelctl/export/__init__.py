"""Run folders written in the formats of the robotics tools (MCAP for Foxglove)."""
