"""``companion review``: read a session log and turn it into a summary, plots and exports."""
