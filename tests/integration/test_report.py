"""The interactive report in a real browser: headless Chromium (Debian's) driven by selenium.

S1 (40 s; its metric windows need the whole run) goes through the five FMUs; with ``UUV_DOC_FIGURES=1``
the test also refreshes docs/figures/report_screenshot.png. Its ``report.html`` is opened from disk with
every network request sent to a dead proxy (so anything not embedded would fail and log an error), and the page is read
back through JavaScript: each plot's traces (plotly's decoded ``_fullData``), their names and points,
compared with the CSV the run wrote. The browser's console must hold no error.
"""

from __future__ import annotations

import os
import re
import shutil
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
import pytest
from helpers import read_csv

from orchestration import RunResult, load_scenario, run
from orchestration.report import decimate, write_report

pytestmark = [pytest.mark.integration, pytest.mark.system_packages("chromium", "chromium-driver")]

ROOT = Path(__file__).resolve().parents[2]
DOC_FIGURES = os.environ.get("UUV_DOC_FIGURES") == "1"

# every trace of every plot: [div id, [[name, type, n points, x0, dx, x, y, z]]] with typed arrays as lists
READ_PLOTS = """
const plain = a => (a === undefined || a === null) ? null : Array.from(a);
return Array.from(document.querySelectorAll('.js-plotly-plot')).map(gd => [gd.id, gd._fullData.map(t => [
    t.name, t.type, (t.type === 'scatter3d' ? t.z : t.y).length, t.x0, t.dx,
    t.type === 'scatter3d' || gd.data[t.index].x !== undefined ? plain(t.x) : null, plain(t.y), plain(t.z)])]);
"""


@pytest.fixture(scope="module")
def browser() -> Iterator[object]:
    """Headless Chromium through chromedriver; the network is a dead proxy, the console log is kept."""
    try:
        from selenium import webdriver
        from selenium.webdriver.chrome.service import Service
    except ImportError:
        pytest.fail("selenium is not installed: pip install -e '.[test]' (or make setup)")
    chromium, driver_exe = shutil.which("chromium"), shutil.which("chromedriver")
    options = webdriver.ChromeOptions()
    options.binary_location = chromium
    for arg in ("--headless=new", "--no-sandbox", "--disable-dev-shm-usage", "--window-size=1400,1000",
                "--proxy-server=127.0.0.1:9", "--proxy-bypass-list=<-loopback>",  # offline: no request succeeds
                "--use-angle=swiftshader", "--enable-unsafe-swiftshader"):  # WebGL (the 3D plot) in software
        options.add_argument(arg)
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(service=Service(driver_exe), options=options)
    try:
        yield driver
    finally:
        driver.quit()


def _open(browser, path: Path) -> tuple[list, list[dict]]:
    """Load the file, wait until every plot is drawn, return (plots, console entries)."""
    from selenium.webdriver.support.ui import WebDriverWait

    browser.get_log("browser")  # drop what earlier pages logged
    browser.get(path.resolve().as_uri())
    WebDriverWait(browser, 60).until(lambda d: d.execute_script(
        "return document.readyState === 'complete' && Array.from(document.querySelectorAll('.js-plotly-plot'))"
        ".every(gd => gd._fullLayout && gd._fullData && gd._fullData.length === gd.data.length)"))
    # two animation frames: the WebGL scene draws asynchronously
    browser.execute_async_script("const done = arguments[0]; requestAnimationFrame(() => requestAnimationFrame(done));")
    plots = browser.execute_script(READ_PLOTS)
    return plots, browser.get_log("browser")


def _errors(log: list[dict]) -> list[str]:
    return [e["message"] for e in log if e["level"] == "SEVERE"]


@pytest.fixture(scope="module")
def s1_runs(s1_file, tmp_path_factory) -> Callable[[str | None], tuple[RunResult, Path]]:
    """S1 of a variant, run once per module into its own folder."""
    folder = tmp_path_factory.mktemp("report")
    cache: dict[str | None, tuple[RunResult, Path]] = {}

    def get(variant: str | None) -> tuple[RunResult, Path]:
        if variant not in cache:
            out = folder / (variant or "base")
            result = run(load_scenario(s1_file, variant), out)
            assert result.ok, result.fault
            cache[variant] = (result, out)
        return cache[variant]

    return get


def _traces(plots: list, div: str) -> dict[str, list]:
    return {t[0]: t for d, traces in plots if d == div for t in traces}


def _signal_traces(plots: list) -> dict[str, list]:
    out: dict[str, list] = {}
    for d, traces in plots:
        if d.startswith("fig-signals-"):
            for t in traces:
                assert t[0] not in out, f"signal {t[0]} plotted twice"
                out[t[0]] = t
    return out


@pytest.mark.slow
def test_report_renders_offline_with_every_signal_trajectory_and_metric(s1_runs, browser, tmp_path) -> None:
    result, out = s1_runs(None)
    report = write_report(result, out / "report.html")
    text = report.read_text()
    # self-contained: no script, style or image fetched from elsewhere
    assert not re.search(r"<(script|link|img)[^>]+(src|href)=", text, re.IGNORECASE)
    plots, log = _open(browser, report)
    assert not _errors(log), _errors(log)
    assert browser.execute_script(  # the 3D scene got a WebGL context and drew into its canvas
        "const s = document.getElementById('fig-trajectory')._fullLayout.scene._scene;"
        "return !!(s && s.glplot && s.glplot.gl && !s.glplot.contextLost && s.glplot.canvas.width > 0"
        " && s.glplot.objects.length >= 2);")

    names, table = read_csv(out / "signals.csv")
    t = table[:, 0]
    traces = _signal_traces(plots)
    assert sorted(traces) == sorted(names[1:])  # every recorded signal, once
    for j, name in enumerate(names[1:], start=1):
        _, kind, n, x0, dx, x, y, _ = traces[name]
        assert kind == "scatter" and n == t.size and x is None  # on the uniform grid: x0 + k dx
        assert x0 == pytest.approx(t[0], abs=1e-12) and dx == pytest.approx(t[1] - t[0], rel=1e-9)
        np.testing.assert_array_equal(np.asarray(y, dtype=np.float32), table[:, j].astype(np.float32))
    # units in the panel titles: every unit recorded appears in its component's figure
    units = result.units
    page_text = browser.find_element("tag name", "body").text
    for unit in {u for u in units.values() if u}:
        assert f"[{unit}]" in page_text, unit

    traj = _traces(plots, "fig-trajectory")
    assert set(traj) == {"plant", "reference"}
    _, kind, n, _, _, x, y, z = traj["plant"]
    assert kind == "scatter3d" and n == t.size
    for got, col in ((x, "plant.x"), (y, "plant.y"), (z, "plant.z")):
        np.testing.assert_array_equal(got, table[:, names.index(col)])
    ref = traj["reference"]  # the setpoint: one marker at (1, 2, -3)
    assert (ref[5], ref[6], ref[7]) == ([1.0], [2.0], [-3.0])

    metric_traces = _traces(plots, "fig-metrics")
    exprs = {spec.expr for spec, _ in result.system.metrics}
    assert set(metric_traces) == exprs
    for spec, parsed in result.system.metrics:
        from orchestration.metrics import evaluate

        expected = np.asarray(evaluate(parsed, result.signals, result.time), dtype=np.float32)
        np.testing.assert_array_equal(np.asarray(metric_traces[spec.expr][6], dtype=np.float32), expected)
    for name, value in result.metrics.items():  # the table shows each value to 6 digits
        assert re.search(rf"{re.escape(name)}\b.*\b{re.escape(f'{value:.6g}')}\b", page_text), name
    assert result.manifest["scenario"]["sha256"] in page_text  # the manifest is shown

    shot = tmp_path / "report.png"
    assert browser.save_screenshot(str(shot))
    _assert_not_blank(shot)
    if DOC_FIGURES:
        shutil.copyfile(shot, ROOT / "docs" / "figures" / "report_screenshot.png")


def _assert_not_blank(png: Path) -> None:
    from PIL import Image

    with Image.open(png) as im:
        colours = im.convert("RGB").getcolors(maxcolors=1 << 20)
    assert colours is not None and len(colours) > 100, "screenshot is (nearly) one colour"


def test_decimation_keeps_every_bucket_extreme() -> None:
    """Against a direct loop over the buckets: the kept samples are exactly each bucket's min and max."""
    rng = np.random.default_rng(3)
    t = np.arange(10_007) * 0.01
    y = np.cumsum(rng.normal(size=t.size))
    y[5000] = 1e3  # a one-sample spike
    td, yd = decimate(t, y, 1000)
    size = -(-t.size // 500)
    expected = sorted({i for a in range(0, t.size, size)
                       for i in (a + int(np.argmin(y[a:a + size])), a + int(np.argmax(y[a:a + size])))})
    np.testing.assert_array_equal(td, t[expected])
    np.testing.assert_array_equal(yd, y[expected])
    assert td.size <= 1000 and 1e3 in yd
    short_t, _ = decimate(t[:50], y[:50], 1000)
    assert short_t.size == 50


@pytest.mark.slow
def test_compare_overlays_the_variants_decimated_from_their_folders(s1_runs, browser, tmp_path) -> None:
    """Two variants read back from their output folders, 1000 points per trace: each trace is one run's
    samples (min-max decimated: in time order, extremes kept), and the page says so."""
    (base, base_dir), (baseline, baseline_dir) = s1_runs(None), s1_runs("baseline")
    report = write_report({"eso_mpc": base_dir, "baseline": baseline_dir}, tmp_path / "report.html", max_points=1000)
    plots, log = _open(browser, report)
    assert not _errors(log), _errors(log)
    traces = _signal_traces(plots)
    runs = {"eso_mpc": read_csv(base_dir / "signals.csv"), "baseline": read_csv(baseline_dir / "signals.csv")}
    assert set(traces) == {f"{label}: {name}" for label, (names, _) in runs.items() for name in names[1:]}
    for label, (names, table) in runs.items():
        t = table[:, 0]
        for j, name in enumerate(names[1:], start=1):
            _, _, n, _, _, x, y, _ = traces[f"{label}: {name}"]
            col = table[:, j]
            assert n <= 1000 and len(x) == n and np.all(np.diff(x) > 0)
            k = np.searchsorted(t, x)
            np.testing.assert_array_equal(t[k], x)  # every point is a recorded sample ...
            np.testing.assert_array_equal(np.asarray(y, dtype=np.float32), col[k].astype(np.float32))  # as recorded
            assert max(y) == np.float32(col.max()) and min(y) == np.float32(col.min()), name
    # the variants differ, so the overlay shows two different curves
    assert np.max(np.abs(base["observer.dhat[4]"] - baseline["observer.dhat[4]"])) > 1e-3
    traj = _traces(plots, "fig-trajectory")
    assert set(traj) == {"eso_mpc: plant", "eso_mpc: reference", "baseline: plant", "baseline: reference"}
    assert traj["baseline: plant"][2] <= 1000 and traj["baseline: plant"][7][-1] == baseline["plant.z"][-1]
    body = browser.find_element("tag name", "body").text
    assert "decimated by min-max buckets" in body
    for label, r in (("eso_mpc", base), ("baseline", baseline)):
        assert f"{r.metrics['rms_position_error']:.6g}" in body, label
    browser.save_screenshot(str(tmp_path / "compare.png"))


@pytest.fixture(scope="module")
def clock_fmu(pythonfmu_fmu) -> Path:
    """The real-time tests' clock FMU (y = t), built with pythonfmu."""
    return pythonfmu_fmu(Path(__file__).parent / "realtime_fmus" / "rt_slow.py")


def test_cli_run_and_compare_write_the_report(clock_fmu, tmp_path) -> None:
    """``uuv-cosim run`` writes report.html beside the CSV; ``compare`` one with every variant overlaid."""
    from orchestration.cli import main

    path = tmp_path / "clock.toml"
    path.write_text(f'[simulation]\nstop = 0.5\nstep = 0.01\n\n[components.clock]\nfmu = "{clock_fmu}"\n\n'
                    '[recording]\nsignals = ["clock.y"]\n\n[[metrics]]\nname = "final_time"\nkind = "final"\n'
                    'expr = "clock.y"\n\n[variants.a]\nstart_values = { clock = { delay = 0.0 } }\n\n'
                    '[variants.b]\nstart_values = { clock = { delay = 0.001 } }\n')
    assert main(["run", str(path), "--out", str(tmp_path / "run"), "--no-progress"]) == 0
    text = (tmp_path / "run" / "report.html").read_text()
    assert '"name":"clock.y"' in text and "final_time" in text
    assert main(["compare", str(path), "--out", str(tmp_path / "compare")]) == 0
    text = (tmp_path / "compare" / "report.html").read_text()
    assert '"name":"a: clock.y"' in text and '"name":"b: clock.y"' in text
