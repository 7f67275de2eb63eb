"""The top-level command's help: what a user reads first."""

from __future__ import annotations

import pytest

from companion import __version__
from companion.cli import main


def test_the_help_says_what_the_program_does_in_plain_words(
        capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as stop:
        main(["--help"])
    assert stop.value.code == 0
    out = capsys.readouterr().out
    assert "docking" in out and "``" not in out  # no developer markup
    for command in ("plan", "run", "demo", "review", "montecarlo"):
        assert f"\n    {command} " in out, out


def test_the_version_is_the_package_version(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as stop:
        main(["--version"])
    assert stop.value.code == 0
    assert __version__ in capsys.readouterr().out
