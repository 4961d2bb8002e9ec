"""cosim view (cosim.runs.view, cosim.runs.view_data): the answers it serves, checked against the run's
own files, and the page in a real headless Chromium (Playwright driving the OS's chromium).

The run folders are made here: a first_order run, a sweep of three first_order runs (--grid k=...)
and a 1 s path-following run for the 3D motion.
"""

from __future__ import annotations

import csv
import io
import json
import re
import shutil
import threading
import urllib.error
import urllib.request
from pathlib import Path

import numpy as np
import pytest

from cosim.cli import main
from cosim.errors import CosimError
from cosim.master.result import Result
from cosim.runs.view import ViewServer, export_html
from cosim.runs.view_data import ViewData
from components.usm.params import UsmParams

ROOT = Path(__file__).resolve().parents[1]
FIRST_ORDER = ROOT / "diagrams" / "first_order.py"
PATH_FOLLOWING = ROOT / "diagrams" / "path_following.py"
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


@pytest.fixture(scope="module")
def folders(tmp_path_factory):
    """``{"run": first_order run, "sweep": its sweep over k, "usm": a 1 s path-following run}``."""
    base = tmp_path_factory.mktemp("view")
    assert main(["run", str(FIRST_ORDER), "--t-end", "1", "--out", str(base / "run"), "--no-progress"]) == 0
    sweep = ["sweep", str(FIRST_ORDER), "--grid", "k=1,4,2", "--t-end", "0.5", "--jobs", "1"]
    assert main([*sweep, "--out", str(base / "sweep"), "--no-progress"]) == 0
    assert main(["run", str(PATH_FOLLOWING), "--t-end", "1", "--out", str(base / "usm"), "--no-progress"]) == 0
    return {name: base / name for name in ("run", "sweep", "usm")}


@pytest.fixture(scope="module")
def servers(folders):
    """A running ViewServer on a free port for each folder, by the same names."""
    running = {name: ViewServer(ViewData(folder), port=0) for name, folder in folders.items()}
    threads = [threading.Thread(target=s.serve_forever, daemon=True) for s in running.values()]
    for thread in threads:
        thread.start()
    yield running
    for server in running.values():
        server.shutdown()
        server.server_close()


def get(server: ViewServer, path: str):
    with urllib.request.urlopen(server.url + path, timeout=30) as response:
        return json.loads(response.read())


# ----- the answers ----------------------------------------------------------------------------------
def test_a_run_folder_lists_every_recorded_signal_and_serves_its_samples_exactly(folders, servers):
    result = Result.load(folders["run"] / "result.npz")
    assert [s["name"] for s in get(servers["run"], "api/signals?run=.")] == result.signals
    index = get(servers["run"], "api/index")
    assert (index["kind"], [r["name"] for r in index["runs"]], index["metrics"]) == ("run", ["."], None)
    for name in result.signals:
        answer = get(servers["run"], f"api/signal?run=.&name={name}")
        assert np.array_equal(answer["t"], result.t)  # JSON keeps every float64 bit (shortest repr)
        assert np.array_equal(np.array(answer["columns"]).T, result[name])


def test_non_finite_samples_are_nulls_the_plot_leaves_out(tmp_path):
    t = np.arange(4.0)
    Result(t, {"x.y": [0.0, np.nan, np.inf, 3.0], "x.n": [1, 2, 3, 4]}).save(tmp_path / "result.npz")
    data = ViewData(tmp_path)
    assert data.signal(".", "x.y")["columns"] == [[0.0, None, None, 3.0]]
    assert data.signal(".", "x.n")["columns"] == [[1.0, 2.0, 3.0, 4.0]]  # integers as JSON numbers
    json.dumps(data.signal(".", "x.y"), allow_nan=False)  # valid JSON: no NaN token


def test_an_unknown_run_or_signal_is_a_404_naming_it_and_what_there_is(servers):
    for path, named in (("api/signal?run=.&name=plant.z", "plant.z"), ("api/signals?run=nope", "nope")):
        with pytest.raises(urllib.error.HTTPError) as caught:
            get(servers["run"], path)
        assert caught.value.code == 404
        error = json.loads(caught.value.read())["error"]
        assert named in error and ("plant.y" in error or "runs: ." in error), error


def test_a_folder_without_results_is_refused_naming_it(tmp_path):
    with pytest.raises(CosimError, match=re.escape(f"'{tmp_path}' holds no run")):
        ViewData(tmp_path)
    assert main(["view", str(tmp_path / "missing"), "--no-browser"]) == 1


def test_a_sweep_folder_has_its_runs_and_the_metrics_table_of_metrics_csv(folders, servers):
    index = get(servers["sweep"], "api/index")
    with (folders["sweep"] / "metrics.csv").open(newline="") as f:
        table = list(csv.reader(f))
    assert index["kind"] == "sweep" and index["metrics"]["header"] == table[0]
    assert [row[0] for row in index["metrics"]["rows"]] == [row[0] for row in table[1:]]
    names = ["k=1.0", "k=2.0", "k=4.0"]  # k is a float parameter
    assert sorted(r["name"] for r in index["runs"]) == sorted(row[0] for row in table[1:]) == names
    column = table[0].index("t_end")
    assert [row[column] for row in index["metrics"]["rows"]] == [float(row[column]) for row in table[1:]]


def test_the_usm_scene_is_the_chain_of_links_from_the_base_position(folders, servers):
    """Each frame: link 1 starts at plant.p, each link ends where the next starts, and each is as long
    as the robot's link (the default robot's lengths)."""
    scene = get(servers["usm"], "api/scene?run=.")
    result = Result.load(folders["usm"] / "result.npz")
    lengths = np.asarray(UsmParams().link_lengths)
    segments = np.array(scene["segments"], dtype=float).reshape(len(scene["t"]), scene["links"], 2, 3)
    assert len(scene["t"]) == min(200, len(result.t)) and scene["links"] == len(lengths)
    assert np.allclose(segments[:, 0, 0], result["plant.p"][scene["samples"]], atol=1e-12)
    assert np.allclose(segments[:, 1:, 0], segments[:, :-1, 1], atol=1e-12)
    assert np.allclose(np.linalg.norm(segments[:, :, 1] - segments[:, :, 0], axis=-1), lengths)
    assert np.array_equal(np.array(scene["trail"]), result["plant.p_e"])


def test_the_usm_scene_draws_the_scenarios_path_when_it_has_one(folders):
    from cosim.runs.diagram_file import load_study

    helix = {"type": "helix", "radius": 20.0, "pitch": -10.0, "centre": [0.0, 30.0, -7.5], "axis": [0.0, 0.0, 1.0]}
    result = Result.load(folders["usm"] / "result.npz")
    path = load_study(PATH_FOLLOWING).scene(result, {"path": helix}, np.array([0, 5]))["path"]
    assert len(path) > 2 and np.allclose(np.hypot(path[:, 0], path[:, 1] - 30.0), 20.0)


def test_a_study_without_a_scene_says_so_instead_of_a_3d_view(servers):
    missing = get(servers["run"], "api/scene?run=.")["missing"]
    assert "first_order.py" in missing and "defines no scene" in missing


def test_html_export_is_one_file_with_plotly_and_every_signal_inlined(folders, tmp_path):
    out = tmp_path / "view.html"
    assert main(["view", str(folders["sweep"]), "--html", str(out)]) == 0
    html = out.read_text()
    assert "<script src=" not in html and "https://" not in html.split("const EMBEDDED")[1][:200]
    embedded = json.loads(html.split("const EMBEDDED = ", 1)[1].split(";\n", 1)[0].replace("<\\/", "</"))
    result = Result.load(folders["sweep"] / "k=2.0" / "result.npz")
    assert np.array_equal(np.array(embedded["signal|k=2.0|plant.y"]["columns"]).T, result["plant.y"])
    assert main(["view", str(folders["sweep"]), "--html", str(out), "--port", "8000"]) == 1


def test_cosim_view_serves_on_the_free_port_it_prints_until_ctrl_c(folders):
    import signal
    import subprocess
    import sys

    exe = Path(sys.executable).with_name("cosim")
    command = [str(exe), "view", str(folders["run"]), "--port", "0", "--no-browser"]
    with subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) as server:
        try:
            line = server.stdout.readline()
            url = re.search(r"at (http://127\.0\.0\.1:(\d+)/) ", line)
            assert url and int(url.group(2)) > 0, line
            with urllib.request.urlopen(url.group(1) + "api/signals?run=.", timeout=30) as response:
                assert [s["name"] for s in json.loads(response.read())] == Result.load(
                    folders["run"] / "result.npz"
                ).signals
        finally:
            server.send_signal(signal.SIGINT)
        assert server.wait(timeout=30) == 0, server.stderr.read()


def test_a_port_in_use_is_an_error_naming_it(folders):
    import socket

    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        with pytest.raises(CosimError, match=f"cannot listen on 127.0.0.1:{port}"):
            ViewServer(ViewData(folders["run"]), port)


def test_a_scene_of_the_wrong_shape_is_refused_naming_the_diagram_file(tmp_path):
    diagram = tmp_path / "bad_scene.py"
    diagram.write_text(
        FIRST_ORDER.read_text()
        .replace(
            "STUDY = Study(build=build, simulation=SIMULATION)",
            "STUDY = Study(build=build, simulation=SIMULATION, scene=lambda r, p, s: {'segments': np.zeros((2, 3))})",
        )
        .replace("from cosim import Diagram", "import numpy as np\nfrom cosim import Diagram")
    )
    assert main(["run", str(diagram), "--t-end", "0.1", "--out", str(tmp_path / "out"), "--no-progress"]) == 0
    with pytest.raises(
        CosimError, match=r"scene\(\) of '.*bad_scene.py' gave segments of shape \(2, 3\), not \(101, n, 2, 3\)"
    ):
        ViewData(tmp_path / "out").scene(".")
    page = export_html(tmp_path / "out", tmp_path / "view.html").read_text()  # the export says it on the page
    assert "gave segments of shape (2, 3), not (101, n, 2, 3)" in page


def test_cli_help_lists_the_view_flags(capsys):
    with pytest.raises(SystemExit):
        main(["view", "--help"])
    text = capsys.readouterr().out
    assert all(flag in text for flag in ("--port", "--no-browser", "--html", "RUN_OR_SWEEP_DIR"))
    import cosim.cli

    assert "cosim view RUN_OR_SWEEP_DIR [--port PORT] [--no-browser] [--html OUT.html]" in cosim.cli.__doc__


# ----- the page, in a real headless browser ------------------------------------------------------
needs_chromium = pytest.mark.skipif(
    CHROMIUM is None, reason="no chromium on PATH (Debian: apt-get install chromium; .ci/run installs it)"
)
"""The browser tests: marked slow too (a few seconds each), so that xdist hands this module out early."""


@pytest.fixture(scope="module")
def browser():
    from playwright.sync_api import sync_playwright

    with sync_playwright() as playwright:
        # SwiftShader: WebGL (plotly's 3D) without a GPU
        launched = playwright.chromium.launch(
            executable_path=CHROMIUM, args=["--enable-unsafe-swiftshader", "--use-angle=swiftshader"]
        )
        yield launched
        launched.close()


def open_page(browser, url: str):
    """A new page at ``url``, loaded (body data-ready), and the console errors it logs."""
    page = browser.new_page(viewport={"width": 1280, "height": 900})
    errors: list[str] = []
    page.on("console", lambda message: errors.append(message.text) if message.type == "error" else None)
    page.on("pageerror", lambda error: errors.append(str(error)))
    page.goto(url)
    page.wait_for_selector("body[data-ready]", timeout=30000)
    assert page.get_attribute("body", "data-ready") == "1", page.inner_text("#message")
    return page, errors


def pixel_spread(png: bytes) -> float:
    """The standard deviation of the picture's grey levels (0 for a blank one)."""
    from PIL import Image

    return float(np.asarray(Image.open(io.BytesIO(png)).convert("L"), dtype=float).std())


@needs_chromium
@pytest.mark.slow
def test_the_page_lists_the_signals_and_draws_a_chosen_one_with_every_sample(browser, servers, folders):
    result = Result.load(folders["run"] / "result.npz")
    page, errors = open_page(browser, servers["run"].url)
    listed = page.eval_on_selector_all("#signal-list input", "boxes => boxes.map(b => b.dataset.signal)")
    assert listed == result.signals
    page.check('#signal-list input[data-signal="plant.y"]')
    page.wait_for_selector('#plot[data-traces="1"]')
    points = page.evaluate("document.getElementById('plot').data.map(trace => trace.y.length)")
    assert points == [len(result.t)]
    assert page.evaluate("document.getElementById('plot').data[0].y[10]") == result["plant.y"][10, 0]
    page.check('#signal-list input[data-signal="err.y"]')
    page.wait_for_selector('#plot[data-traces="2"]')
    assert pixel_spread(page.locator("#plot").screenshot()) > 10
    assert errors == []
    page.close()


@needs_chromium
@pytest.mark.slow
def test_the_sweep_table_sorts_and_its_runs_overlay(browser, servers):
    page, errors = open_page(browser, servers["sweep"].url)
    header = page.eval_on_selector_all("#metrics th", "cells => cells.map(c => c.dataset.column)")
    k = page.eval_on_selector_all("#metrics th", "cells => cells.map(c => c.textContent)").index("k")

    def column():
        return page.eval_on_selector_all(
            f"#metrics tbody tr td:nth-child({k + 1})", "cells => cells.map(c => +c.textContent)"
        )

    assert len(header) > 3 and sorted(column()) == [1, 2, 4]
    page.click(f'#metrics th[data-column="{k}"]')
    assert column() == [1, 2, 4]
    page.click(f'#metrics th[data-column="{k}"]')
    assert column() == [4, 2, 1]
    page.click('#metrics a[data-run="k=4.0"]')  # a run of the table joins the compared runs
    page.wait_for_selector('#run-list input[data-run="k=4.0"]:checked')
    page.check('#signal-list input[data-signal="plant.y"]')
    page.wait_for_selector('#plot[data-traces="2"]')
    names = page.evaluate("document.getElementById('plot').data.map(trace => trace.name)")
    assert names == ["k=1.0: plant.y", "k=4.0: plant.y"]
    assert errors == []
    page.close()


@needs_chromium
@pytest.mark.slow
def test_the_3d_motion_plays(browser, servers):
    page, errors = open_page(browser, servers["usm"].url)
    page.wait_for_selector("#motion .main-svg", timeout=30000)
    assert page.inner_text("#scene-time") == "t = 0.00 s"
    first = page.locator("#motion").screenshot()
    page.click("#play")
    page.wait_for_function("+document.getElementById('scene-section').dataset.frame >= 5", timeout=30000)
    page.click("#play")  # pause
    assert page.inner_text("#scene-time") != "t = 0.00 s"
    moved = page.locator("#motion").screenshot()
    assert pixel_spread(moved) > 10 and moved != first
    assert errors == []
    page.close()


@needs_chromium
@pytest.mark.slow
def test_the_exported_file_opens_from_disk_with_no_server(browser, folders, tmp_path):
    out = export_html(folders["run"], tmp_path / "run.html")
    page, errors = open_page(browser, out.as_uri())
    page.check('#signal-list input[data-signal="plant.y"]')
    page.wait_for_selector('#plot[data-traces="1"]')
    assert errors == []
    page.close()


@needs_chromium
@pytest.mark.slow
def test_compared_runs_list_every_signal_of_any_of_them_and_draw_it_where_recorded(browser, tmp_path):
    t = np.linspace(0.0, 1.0, 11)
    Result(t, {"a.y": t}).save(tmp_path / "one" / "result.npz")
    Result(t, {"a.y": 2 * t, "b.y": np.stack([t, -t], axis=1)}).save(tmp_path / "two" / "result.csv")
    Result(t, {"a.y": t}).save(tmp_path / ".staging" / "result.npz")  # a hidden folder is no run
    data = ViewData(tmp_path)
    assert (data.kind, list(data.runs)) == ("sweep", ["one", "two"])
    server = ViewServer(data, port=0)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    try:
        page, errors = open_page(browser, server.url)
        page.check('#run-list input[data-run="two"]')
        page.wait_for_selector('#signal-list input[data-signal="b.y"]')
        page.check('#signal-list input[data-signal="b.y"]')
        page.wait_for_selector('#plot[data-traces="2"]')  # b.y[0], b.y[1] of run two; run one has no b.y
        names = page.evaluate("document.getElementById('plot').data.map(trace => trace.name)")
        assert names == ["two: b.y[0]", "two: b.y[1]"] and errors == []
        page.close()
    finally:
        server.shutdown()
        server.server_close()
