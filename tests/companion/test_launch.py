"""The console scripts' entry points: a Ctrl-C while the command's modules load."""

from __future__ import annotations

import importlib
import tomllib
from collections.abc import Callable
from pathlib import Path
from types import ModuleType

import pytest

from companion import launch

ROOT = Path(__file__).resolve().parents[2]


def test_the_console_scripts_are_the_launchers() -> None:
    scripts = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["scripts"]
    assert scripts == {"companion": "companion.launch:companion",
                       "sitl-sim": "companion.launch:sitl_sim"}


@pytest.mark.parametrize("command", ["companion", "sitl_sim"])
def test_a_ctrl_c_while_the_modules_load_is_one_line_and_exit_130(
        command: str, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    def interrupted(name: str) -> ModuleType:
        raise KeyboardInterrupt

    monkeypatch.setattr(importlib, "import_module", interrupted)
    assert getattr(launch, command)() == 130
    assert capsys.readouterr().err == "interrupted\n"


def _fake(main: Callable[[], int]) -> Callable[[str], ModuleType]:
    def import_module(name: str) -> ModuleType:
        module = ModuleType(name)
        module.main = main  # type: ignore[attr-defined]
        return module
    return import_module


def test_the_launcher_runs_the_command_and_returns_its_code(
        monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(importlib, "import_module", _fake(lambda: 3))
    assert launch.companion() == 3


def test_a_ctrl_c_in_the_command_is_one_line_and_exit_130_too(
        monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    def interrupted() -> int:
        raise KeyboardInterrupt

    monkeypatch.setattr(importlib, "import_module", _fake(interrupted))
    assert launch.sitl_sim() == 130
    assert capsys.readouterr().err == "interrupted\n"
