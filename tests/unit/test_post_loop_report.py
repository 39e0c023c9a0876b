"""report.html written as bytes with plotly.js's file copied in (issue 13): the page is the one the report wrote
as a text string before, byte for byte: plotly.js as plotly ships it (``plotly.offline.get_plotlyjs``), the
rest UTF-8; a plotly.js with carriage returns is read as text (universal newlines), as before."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from orchestration import report
from orchestration.report import ReportRun, write_report


def _run() -> ReportRun:
    t = np.linspace(0.0, 2.0, 201)
    return ReportRun(label="naïve run", time=t, signals={"plant.x": np.sin(t), "plant.y": np.cos(t),
                                                           "controller.u": t**2},
                     units={"plant.x": "m", "plant.y": "m", "controller.u": "N·m"},
                     metrics={"rms": {"value": 0.5, "kind": "rms", "expr": "plant.x", "window": [0.5, 2.0]}},
                     manifest={"scenario": {"name": "s", "variant": None}, "note": "ünïcode"})


def test_page_is_plotlys_script_between_utf8_text(tmp_path: Path) -> None:
    from plotly.offline import get_plotlyjs

    page = write_report(_run(), tmp_path / "report.html", title="Ωmega").read_bytes()
    js = get_plotlyjs().encode("utf-8")
    head, sep, rest = page.partition(b'<script type="text/javascript">')
    assert sep and head.startswith(b"<!DOCTYPE html>\n") and b"<title>\xce\xa9mega</title>" in head
    assert rest.startswith(js) and rest[len(js):].startswith(b"</script></head><body>\n")
    text = page.decode("utf-8")          # one UTF-8 document (raises otherwise)
    assert text.endswith("\n</body></html>\n") and text.count(get_plotlyjs()) == 1
    assert "<title>Ωmega</title>" in text and "\\u00fcn\\u00efcode" in text   # the manifest as JSON


def test_carriage_returns_read_as_text(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A plotly.js with CR LF and CR: its lines end in LF in the page, as the text read of before made them."""
    package = tmp_path / "site" / "plotly"
    (package / "package_data").mkdir(parents=True)
    (package / "__init__.py").write_text("")
    (package / "package_data" / "plotly.min.js").write_bytes("a\r\nb\rc é\n".encode())
    for name in [m for m in sys.modules if m == "plotly" or m.startswith("plotly.")]:
        monkeypatch.delitem(sys.modules, name)
    monkeypatch.syspath_prepend(str(tmp_path / "site"))
    assert report._plotlyjs() == "a\nb\nc é\n".encode()
    (package / "package_data" / "plotly.min.js").write_bytes("x é\n".encode())
    assert report._plotlyjs() == "x é\n".encode()
