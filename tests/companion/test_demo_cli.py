"""``companion demo``'s answers to bad input, before it starts anything: one line, exit 2."""

from __future__ import annotations

from pathlib import Path

import pytest

from companion.cli import main


@pytest.mark.parametrize(("args", "named"), [
    (["{tmp}/missing.toml"], "missing.toml"),
    (["--speedup", "0"], "--speedup"),
    (["--speedup", "1000"], "--speedup"),
    (["--out", "{tmp}/taken"], "--out"),
])
def test_bad_input_is_one_line_and_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                          args: list[str], named: str) -> None:
    (tmp_path / "taken").write_text("mine")
    argv = ["demo", *(a.format(tmp=tmp_path) for a in args)]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and named in err, err
    assert (tmp_path / "taken").read_text() == "mine"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["taken"], "nothing started"
