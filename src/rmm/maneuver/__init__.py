"""Avoidance-maneuver planning: the GSOC sweep (Aida §3), McKinley's analytic trade space, Chan's
sizing and minimum-Δv direction."""

from rmm.maneuver.gsoc import Conjunction, SweepResult, sweep

__all__ = ["Conjunction", "SweepResult", "sweep"]
