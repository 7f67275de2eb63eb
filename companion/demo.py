"""``companion demo [CONFIG] [--speedup K] [--out DIR]``: the whole loop on this machine.

Starts the daemon (in this process) listening on a free loopback port, then the emulator
(``python -m sitl_sim``, sped up) sending to it, prints what happens (state changes, the
distance to the dock, the dock's verdict), and ends with the review of the session: the
summary and the plots, written to a folder it names. Without CONFIG it flies the paper's
scenario (shipped with the package). Exit 2 for bad input (the config's ``[sim]`` included,
read with the emulator's own parser, before anything starts); else the daemon's exit code
(3 no feasible plan, 4 gave up) or, when the daemon ended well, 0 when the vehicle docked
and 1 otherwise. An emulator that exits with an error stops the demo at once (exit 1).
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import math
import signal
import socket
import subprocess
import sys
import threading
from collections.abc import Callable
from importlib import resources
from pathlib import Path
from types import FrameType
from typing import Any

from companion.atomic_write import unusable_output_folder
from companion.daemon import Daemon, DaemonOptions, check_companion_files
from companion.errors import CompanionError
from companion.review.cli_review import review_main
from sitl_sim.parts import check_emulator_files
from sitl_sim.sim_config import load_whole_scenario, sim_config_of

PROGRESS_PERIOD_S = 5.0
EMULATOR_STOP_S = 10.0  # wall seconds the emulator gets to write its verdict and exit
VERDICT_GRACE_S = 2.0  # wall seconds the daemon gets to end after the emulator's verdict


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("config", nargs="?", metavar="CONFIG",
                   help="scenario TOML file (default: the paper's scenario)")
    p.add_argument("--speedup", type=float, default=20.0, metavar="K",
                   help="emulator speed-up, in (0, 100] (default 20)")
    p.add_argument("--out", metavar="DIR",
                   help="folder for the logs, the review and the plots "
                        "(default ./companion-demo-<UTC time>)")


def _say(text: str, *, err: bool = False) -> None:
    stream = sys.stderr if err else sys.stdout
    stream.write(text + "\n")
    stream.flush()


def _log_tail(path: Path) -> str:
    """The last non-blank line of ``path`` ('' when there is none)."""
    try:
        lines = path.read_text(encoding="utf-8", errors="replace").splitlines()
    except OSError:
        return ""
    return next((ln.strip() for ln in reversed(lines) if ln.strip()), "")


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class _Progress:
    """Prints the run as it goes and starts the emulator when the daemon is ready."""

    def __init__(self, argv: list[str], out_dir: Path, dock: tuple[float, float, float],
                 stop_daemon: Callable[[], None]) -> None:
        self.argv = argv
        self.out_dir = out_dir
        self.dock = dock
        self.stop_daemon = stop_daemon
        self.emulator: subprocess.Popen[bytes] | None = None
        self.failure = ""  # why the emulator exited with an error while the daemon ran
        self._finished = threading.Event()
        self._watcher: threading.Thread | None = None
        self._next_t = 0.0
        self._verdict = ""

    def _watch(self, emulator: subprocess.Popen[bytes]) -> None:
        """An emulator that exits with an error (a vehicle file it cannot read, a link it
        cannot open) stops the daemon, which would otherwise wait for its vehicle for ever.
        So does one that exits having judged the docking (``--exit-on-dock``), once the
        daemon has had ``VERDICT_GRACE_S`` to end on its own: after a collision the
        companion backed off to retry, lost the link and waited 27 s of wall time for its
        max time, 600 s of vehicle time, on the clock it extrapolates."""
        code = emulator.wait()
        if self._finished.is_set():
            return
        if code != 0:
            tail = _log_tail(self.out_dir / "emulator.log") or "its log is empty"
            self.failure = f"the emulator exited with code {code}: {tail}"
            self.stop_daemon()
        elif not self._finished.wait(VERDICT_GRACE_S):
            _say(f"the emulator judged the docking ({self._verdict or 'its verdict'}) and "
                 "exited: stopping the companion")
            self.stop_daemon()

    def finish(self, grace_s: float) -> None:
        """The daemon is done: give the emulator ``grace_s`` to exit, then stop it."""
        self._finished.set()
        emu = self.emulator
        if emu is None:
            return
        try:
            emu.wait(timeout=grace_s)
        except subprocess.TimeoutExpired:
            emu.terminate()
            try:
                emu.wait(timeout=EMULATOR_STOP_S)
            except subprocess.TimeoutExpired:
                emu.kill()
                emu.wait()
        if self._watcher is not None:
            self._watcher.join()

    def __call__(self, kind: str, data: dict[str, Any]) -> None:
        if kind == "ready":
            log = (self.out_dir / "emulator.log").open("wb")
            self.emulator = subprocess.Popen(self.argv, stdout=log, stderr=subprocess.STDOUT)
            log.close()
            self._watcher = threading.Thread(target=self._watch, args=(self.emulator,),
                                             name="emulator-watch", daemon=True)
            self._watcher.start()
            _say(f"emulator started (pid {self.emulator.pid}); session log {data['log_path']}")
        elif kind == "state":
            _say(f"[t {data['t_boot_s']:6.1f} s] {data['state']:<14} {data['reason']}")
        elif kind == "plan":
            ok = "feasible" if data["feasible"] else f"infeasible ({data['message']})"
            _say(f"             plan ({data['trigger']}): {ok}, {data['wall_time_s']:.2f} s "
                  "to compute")
        elif kind == "setpoint" and data["t_boot_s"] >= self._next_t:
            self._next_t = data["t_boot_s"] + PROGRESS_PERIOD_S
            d = math.dist(data["position_ned_m"], self.dock)
            _say(f"[t {data['t_boot_s']:6.1f} s]   {d:6.1f} m to the dock mouth")
        elif kind == "statustext" and data["text"].startswith("Dock:"):
            self._verdict = data["text"]


def _stop_on_signals(daemon: Daemon, stopped_by: list[int]) -> dict[signal.Signals, Any]:
    """SIGINT (a Ctrl-C) and SIGTERM stop the daemon and append their number to
    ``stopped_by``, which ends the demo after the daemon without its review. Returns the
    handlers these replace."""
    previous = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM)}

    def _stop(signum: int, _frame: FrameType | None) -> None:
        stopped_by.append(signum)
        daemon.request_stop()

    signal.signal(signal.SIGINT, _stop)
    signal.signal(signal.SIGTERM, _stop)
    return previous


def _restore_signals(previous: dict[signal.Signals, Any]) -> None:
    for sig, handler in previous.items():
        if handler is not None:  # None: a handler not set from Python, left as it is
            signal.signal(sig, handler)


def run(ns: argparse.Namespace) -> int:
    if ns.config is None:
        ref = resources.files("companion") / "data" / "paper.toml"
        with resources.as_file(ref) as path:
            config = Path(path)
    else:
        config = Path(ns.config)
    if not (math.isfinite(ns.speedup) and 0.0 < ns.speedup <= 100.0):
        _say(f"companion demo: --speedup must be in (0, 100], got {ns.speedup}",
              err=True)
        return 2
    try:
        # the whole config, [sim] and the files it names too, and the companion's signing
        # key: refused here, before anything starts or is written, not in the emulator's log
        sc = load_whole_scenario(config)
        check_emulator_files(sc, sim_config_of(sc))
        check_companion_files(sc)
    except CompanionError as exc:
        _say(f"companion demo: {exc}", err=True)
        return 2
    stamp = dt.datetime.now(dt.UTC).strftime("%Y%m%dT%H%M%SZ")
    out = f"companion-demo-{stamp}" if ns.out is None else ns.out
    why = unusable_output_folder(out)  # before the banner: a folder the daemon cannot use
    if why:
        _say(f"companion demo: --out {out}: {why}", err=True)
        return 2
    out_dir = Path(out).resolve()
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        _say(f"companion demo: --out {out}: cannot create ({exc.strerror or exc})", err=True)
        return 2
    port = _free_port()
    result_path, truth_path = out_dir / "result.json", out_dir / "truth.mcap"
    argv = [sys.executable, "-m", "sitl_sim", str(config), "--mavlink",
            f"udpout:127.0.0.1:{port}", "--speedup", str(ns.speedup), "--exit-on-dock",
            "--max-time", "600", "--result", str(result_path), "--log", str(truth_path)]
    _say(f"demo: scenario '{sc.name}' from {config}, emulator at {ns.speedup:g}x, "
          f"output in {out_dir}")
    daemon = Daemon(sc, DaemonOptions(url=f"udpin:127.0.0.1:{port}", log_dir=out_dir / "logs",
                                      auto_start=True, max_time_s=600.0))
    progress = _Progress(argv, out_dir, sc.dock.position_ned_m, daemon.request_stop)
    daemon.listener = progress
    stopped_by: list[int] = []
    previous = _stop_on_signals(daemon, stopped_by)
    res = None
    try:
        res = daemon.run()
    except CompanionError as exc:
        _say(f"companion demo: {exc}", err=True)
        return 1
    finally:  # a daemon that did not end well will see no verdict: no grace for the emulator
        ended_well = res is not None and res.exit_code == 0 and not stopped_by
        progress.finish(EMULATOR_STOP_S if ended_well else 0.0)
        _restore_signals(previous)
    if stopped_by:  # the emulator stopped: no verdict to wait for, no review
        if stopped_by[0] == signal.SIGINT:
            raise KeyboardInterrupt  # companion.cli's: "interrupted", 130
        _say("terminated", err=True)
        return 128 + signal.SIGTERM
    if progress.failure:
        _say(f"companion demo: {progress.failure}", err=True)
        return 1
    verdict = json.loads(result_path.read_text()) if result_path.exists() else {}
    outcome = verdict.get("outcome", "no verdict")
    _say(f"outcome: {outcome}" + (
        f" (mouth offset {verdict['mouth_offset_m']:.2f} m, approach angle "
        f"{verdict['approach_angle_deg']:.1f} deg, {verdict['speed_mps']:.2f} m/s, at "
        f"{verdict['sim_time_s']:.1f} s); guidance {res.state.value}: {res.reason}"
        if outcome != "no verdict" and verdict.get("mouth_offset_m") is not None
        else f"; guidance {res.state.value}: {res.reason}"))
    if res.log_path is None:
        return 1
    plots = out_dir / "review"
    _say(f"\nreview of {res.log_path} (plots in {plots}):")
    args = [str(res.log_path), "--plots", str(plots)]
    if truth_path.exists():
        args += ["--truth", str(truth_path)]
    review_main(args)  # a Ctrl-C in it goes on to companion.cli: "interrupted", 130
    _say(f"\ndemo finished: {outcome}; everything is in {out_dir}")
    if res.exit_code != 0:
        return res.exit_code
    return 0 if outcome == "docked" else 1
