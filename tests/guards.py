"""Timeouts in the tests guard against a hang, never measure speed: one generous value, long
past any run on a loaded 2-core machine (speed is measured by `make bench`)."""

HANG = 1800  # s
