"""rmm — conjunction risk assessment and avoidance maneuver planning from CCSDS CDMs."""

__version__ = "0.1.0"
