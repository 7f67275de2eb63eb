"""Onboard docking guidance companion: IDVD planner, guidance daemon, session logs."""

__version__ = "0.1.0"
