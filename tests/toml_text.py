"""Scenario text for tests: keys added to a section of a TOML document."""

from __future__ import annotations


def with_keys(text: str, section: str, body: str) -> str:
    """``text`` with the lines ``body`` in its ``[section]``: under the section's header
    when the text has one (TOML refuses a table declared twice), else in a new section at
    the end."""
    header = f"[{section}]\n"
    if text.startswith(header):
        cut = len(header)
    else:
        at = text.find("\n" + header)
        if at < 0:
            return f"{text.rstrip()}\n\n{header}{body.rstrip()}\n"
        cut = at + 1 + len(header)
    return f"{text[:cut]}{body.rstrip()}\n{text[cut:]}"
