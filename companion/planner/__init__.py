"""The IDVD docking planner (pure, re-entrant)."""
