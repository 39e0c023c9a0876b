"""The command line's guard's words for a run it had to kill (orchestration.guard), from its breadcrumbs."""

from __future__ import annotations

import json
import signal
from pathlib import Path

from orchestration import guard


def crumb(inside: bool, t: float, component: str = "observer", call: str = "fmi2DoStep") -> tuple:
    return int(inside), t, component.encode().ljust(64, b"\0"), call.encode().ljust(48, b"\0")


def test_a_run_that_went_on_stepping_is_not_called_hung(capsys, tmp_path: Path) -> None:
    """Killed at the end of the grace period inside a call, but at another time than at the interrupt: the run went
    on (something took the interrupt over); blaming the component in whose call the kill landed was wrong."""
    manifest = tmp_path / "manifest.json"
    manifest.write_text(json.dumps({"status": "running"}))
    guard._report_killed("no stop within 20 s of SIGTERM", signal.SIGTERM, crumb(True, 7.5), manifest,
                         crumb(True, 1.25, "plant"))
    (line,) = capsys.readouterr().err.splitlines()
    assert line.startswith("error: interrupted (SIGTERM), and the run did not stop (no stop within 20 s of SIGTERM): "
                           "killed while it went on stepping (from t=1.25 s to t=7.5 s)")
    assert "hung" not in line and "--isolate all" in line
    assert json.loads(manifest.read_text()) == {"status": "interrupted", "fault": line.removeprefix("error: ")}


def test_a_run_stuck_in_one_call_is_called_hung_there(capsys) -> None:
    guard._report_killed("no stop within 20 s of SIGINT", signal.SIGINT, crumb(True, 1.0, "controller"), None,
                         crumb(True, 1.0, "controller"))
    (line,) = capsys.readouterr().err.splitlines()
    assert "killed inside fmi2DoStep of component 'controller' at t=1 s, an FMU hung in the master's process" in line
    assert "--isolate controller --timeout S" in line
