"""``cosim view``: a run or sweep folder in the browser, served on 127.0.0.1 or written as one HTML file.

The page (``view_page.html`` beside this module, package data) draws with plotly.js, the copy that
plotly's Python package ships (``plotly.min.js``): it is served from this server or inlined into
the exported file, so nothing is fetched from the internet. The server is the standard library's
``http.server``; the page asks it, as JSON (``cosim.runs.view_data``):

* ``GET /api/index``                       -- the runs and the sweep's metrics table;
* ``GET /api/signals?run=RUN``             -- the recorded signals of RUN and their columns;
* ``GET /api/signal?run=RUN&name=SIGNAL``  -- time [s] and columns of one signal;
* ``GET /api/scene?run=RUN``               -- the study's 3D motion of RUN (``Study.scene``).

A request the data cannot answer (no such run or signal) gets 404 and ``{"error": message}``.
``export_html`` writes every answer into the page instead (``EMBEDDED``, keyed by ``answer_key``),
so the file opens from disk with no server.
"""

from __future__ import annotations

import json
import sys
import threading
import webbrowser
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from typing import Any, Callable
from urllib.parse import parse_qs, urlsplit

from cosim.errors import CosimError, cut
from cosim.files import write_text
from cosim.runs.view_data import ViewData

PAGE = Path(__file__).with_name("view_page.html")
HOST = "127.0.0.1"
ENDPOINTS: dict[str, Callable[[ViewData, str, str], Any]] = {
    "index": lambda data, run, name: data.index(),
    "signals": lambda data, run, name: data.signals(run),
    "signal": lambda data, run, name: data.signal(run, name),
    "scene": lambda data, run, name: data.scene(run),
}
"""What each ``/api/KIND`` answers, from the request's ``run`` and ``name``."""


def answer_key(kind: str, run: str = "", name: str = "") -> str:
    """The key of an answer in an exported page's ``EMBEDDED`` (the page's ``answerKey``)."""
    return f"{kind}|{run}|{name}"


def plotly_js() -> str:
    """The text of plotly.min.js as plotly's Python package ships it."""
    try:
        from plotly.offline import get_plotlyjs
    except ImportError as exc:
        raise CosimError("cosim view draws with plotly: pip install 'usm-cosim[view]' (or plotly)") from exc
    return get_plotlyjs()


def page(embedded: dict[str, Any] | None = None) -> str:
    """The page's HTML: loading plotly.min.js from the server, or (``embedded`` answers given) with
    plotly.js and the answers inlined."""
    html = PAGE.read_text(encoding="utf-8")
    if embedded is None:
        return html.replace("<!--PLOTLY-->", '<script src="plotly.min.js"></script>')
    data = json.dumps(embedded, allow_nan=False, separators=(",", ":")).replace("</", "<\\/")
    script = "<script>" + plotly_js().replace("</script", "<\\/script") + "</script>"
    return html.replace("<!--PLOTLY-->", script).replace("const EMBEDDED = null;", f"const EMBEDDED = {data};")


def export_html(folder: str | Path, out: str | Path) -> Path:
    """Write the view of ``folder`` into the one self-contained file ``out``: every run's signals,
    its scene and the metrics table inlined (a sweep of many long runs makes a large file)."""
    data = ViewData(folder)
    embedded = {answer_key("index"): data.index()}
    for run in data.runs:
        embedded[answer_key("signals", run)] = data.signals(run)
        try:
            embedded[answer_key("scene", run)] = data.scene(run)
        except CosimError as exc:  # said on the page, as the server says it (a 404 with the message)
            embedded[answer_key("scene", run)] = {"missing": str(exc)}
        for signal in data.result(run).signals:
            embedded[answer_key("signal", run, signal)] = data.signal(run, signal)
    write_text(Path(out), page(embedded))
    return Path(out)


class ViewServer(ThreadingHTTPServer):
    """Serves the page, plotly.min.js and ``ENDPOINTS`` of ``data`` on 127.0.0.1:``port`` (0: a free port)."""

    daemon_threads = True

    def __init__(self, data: ViewData, port: int = 0):
        self.data = data
        self.lock = threading.Lock()  # one request at a time reads the result files
        self.page = page().encode()
        self.plotly = plotly_js().encode()
        try:
            super().__init__((HOST, port), ViewHandler)
        except OSError as exc:
            raise CosimError(f"cosim view: cannot listen on {HOST}:{port}: {exc.strerror or exc}") from exc

    @property
    def url(self) -> str:
        return f"http://{HOST}:{self.server_address[1]}/"


class ViewHandler(BaseHTTPRequestHandler):
    server: ViewServer

    def do_GET(self) -> None:
        url = urlsplit(self.path)
        if url.path in ("/", "/index.html"):
            return self.send(200, "text/html; charset=utf-8", self.server.page)
        if url.path == "/plotly.min.js":
            return self.send(200, "application/javascript", self.server.plotly)
        kind = url.path.removeprefix("/api/")
        if kind not in ENDPOINTS:
            return self.send_json(404, {"error": f"no page {url.path}; the API is /api/{{{','.join(ENDPOINTS)}}}"})
        query = parse_qs(url.query)
        run, name = query.get("run", [""])[0], query.get("name", [""])[0]
        try:
            with self.server.lock:
                body = ENDPOINTS[kind](self.server.data, run, name)
        except CosimError as exc:
            return self.send_json(404, {"error": cut(exc, 1000)})
        except Exception as exc:  # a broken result file: said on the page, the server goes on
            return self.send_json(500, {"error": cut(f"{type(exc).__name__}: {exc}", 1000)})
        self.send_json(200, body)

    def send_json(self, status: int, body: Any) -> None:
        self.send(status, "application/json", json.dumps(body, allow_nan=False, separators=(",", ":")).encode())

    def send(self, status: int, content_type: str, body: bytes) -> None:
        self.send_response(status)
        self.send_header("Content-Type", content_type)
        self.send_header("Content-Length", str(len(body)))
        self.send_header("Cache-Control", "no-store")
        self.end_headers()
        self.wfile.write(body)

    def log_message(self, format: str, *args) -> None:
        if not str(args[1] if len(args) > 1 else "").startswith("2"):  # errors only
            sys.stderr.write(f"cosim view: {self.address_string()} {format % args}\n")


def serve(folder: str | Path, port: int = 0, open_browser: bool = True) -> None:
    """Serve the view of ``folder`` until Ctrl-C, printing its address; open it in the browser."""
    server = ViewServer(ViewData(folder), port)
    print(f"cosim view: {folder} at {server.url} (Ctrl-C stops)", flush=True)
    if open_browser:
        webbrowser.open(server.url)
    try:
        server.serve_forever()
    except KeyboardInterrupt:
        pass
    finally:
        server.server_close()
