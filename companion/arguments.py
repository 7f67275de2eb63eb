"""Command-line argument types shared by the project's commands."""

from __future__ import annotations

import argparse
import math


def positive_float(text: str) -> float:
    """An argparse type: a finite number > 0, or a usage error naming the text."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not math.isfinite(value) or value <= 0.0:
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text!r}")
    return value
