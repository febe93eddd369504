"""The viewer's HTTP side: the standard library's ``ThreadingHTTPServer`` serving the page and the JSON API.

Routing is by exact path against two fixed tables (static files held in memory, API handlers), so no part of a
request path ever reaches the file system. Bodies are JSON objects of at most ``MAX_BODY`` bytes, posted with
``Content-Type: application/json`` (a cross-site form cannot send that without a CORS preflight, which is never
granted). Every bad request gets HTTP 400 and a one-line ``{"error": ...}``.
"""

from __future__ import annotations

import contextlib
import json
import sys
import threading
from collections.abc import Iterator
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from importlib import resources
from urllib.parse import urlsplit

from upathfinder.errors import InputError, UPathError
from upathfinder.view import api

__all__ = ["MAX_BODY", "ViewServer", "make_server", "running", "is_loopback"]

#: Largest request body (a 512x512 map is about 270 kB of JSON).
MAX_BODY = 1 << 20
_STATIC = {"/": ("index.html", "text/html; charset=utf-8"),
           "/index.html": ("index.html", "text/html; charset=utf-8"),
           "/app.js": ("app.js", "text/javascript; charset=utf-8"),
           "/style.css": ("style.css", "text/css; charset=utf-8")}
_POST = {"/api/map": api.handle_map, "/api/plan": api.handle_plan, "/api/predict": api.handle_predict,
         "/api/truth": api.handle_truth, "/api/export": api.handle_export}
# The page loads nothing from elsewhere; the policy makes the browser enforce that it stays offline.
_CSP = "default-src 'self'; img-src 'self' blob: data:; object-src 'none'; frame-ancestors 'none'"


def _load_static() -> dict[str, tuple[bytes, str]]:
    root = resources.files("upathfinder.view") / "static"
    return {route: ((root / name).read_bytes(), ctype) for route, (name, ctype) in _STATIC.items()}


def is_loopback(host: str) -> bool:
    """Whether a bind address is reachable from this machine only.

    Example:
        >>> is_loopback("127.0.0.1"), is_loopback("0.0.0.0")
        (True, False)
    """
    return host in ("localhost", "::1") or host.startswith("127.")


class _Handler(BaseHTTPRequestHandler):
    server: ViewServer
    # HTTP/1.0: one request per connection, so a handler thread never lingers on an idle keep-alive socket.
    protocol_version = "HTTP/1.0"
    timeout = 30

    def log_message(self, format: str, *args) -> None:  # noqa: A002 (the base class's name)
        if self.server.log:
            sys.stderr.write(f"upathfinder view: {self.address_string()} {format % args}\n")

    def _send(self, status: int, body: bytes, ctype: str, extra: dict | None = None) -> None:
        self.send_response(status)
        self.send_header("Content-Type", ctype)
        self.send_header("Content-Length", str(len(body)))
        self.send_header("Cache-Control", "no-store")
        self.send_header("X-Content-Type-Options", "nosniff")
        self.send_header("Content-Security-Policy", _CSP)
        for k, v in (extra or {}).items():
            self.send_header(k, v)
        self.end_headers()
        if self.command != "HEAD":
            self.wfile.write(body)

    def _json(self, status: int, obj: dict) -> None:
        self._send(status, json.dumps(obj, allow_nan=False).encode(), "application/json")

    def _error(self, status: int, message: str) -> None:
        self._json(status, {"error": " ".join(str(message).split())})

    def _host_ok(self) -> bool:
        # On loopback, a Host other than this machine's names means a page elsewhere reached us through DNS
        # rebinding: refuse it, so no other site can read the viewer's answers.
        if not self.server.loopback:
            return True
        host = (self.headers.get("Host") or "").rsplit(":", 1)[0].strip("[]").lower()
        if host in ("localhost", "::1") or host.startswith("127."):
            return True
        self._error(400, "unexpected Host header (the viewer answers to localhost / 127.0.0.1 only)")
        return False

    def do_GET(self) -> None:
        if not self._host_ok():
            return
        path = urlsplit(self.path).path
        if path in self.server.static:
            body, ctype = self.server.static[path]
            self._send(200, body, ctype)
        elif path == "/api/info":
            self._json(200, api.handle_info(self.server.data))
        elif path in _POST:
            self._error(405, f"{path} takes POST")
        else:
            self._error(404, f"no such page: {path[:80]}")

    do_HEAD = do_GET

    def _body(self) -> dict:
        ctype = self.headers.get("Content-Type", "").split(";")[0].strip().lower()
        if ctype != "application/json":
            raise InputError("Content-Type must be application/json")
        length = self.headers.get("Content-Length")
        if length is None or not length.isdigit():
            raise InputError("request needs a Content-Length")
        if int(length) > MAX_BODY:
            raise InputError(f"request body of {length} bytes is over the limit of {MAX_BODY} bytes")
        raw = self.rfile.read(int(length))
        try:
            req = json.loads(raw)
        except (UnicodeDecodeError, json.JSONDecodeError) as e:
            raise InputError(f"malformed JSON: {e}") from None
        if not isinstance(req, dict):
            raise InputError("request body must be a JSON object")
        return req

    def do_POST(self) -> None:
        if not self._host_ok():
            return
        path = urlsplit(self.path).path
        handler = _POST.get(path)
        if handler is None:
            self._error(404, f"no such API: {path[:80]}")
            return
        try:
            req = self._body()
            with self.server.compute:
                out = handler(self.server.data, req)
        except UPathError as e:
            self._error(400, str(e))
            return
        except Exception as e:  # a bug must still answer one line, and the server must keep serving
            self.log_error("internal error on %s: %r", path, e)
            self._error(500, f"internal error: {type(e).__name__}: {e}")
            return
        if isinstance(out, str):
            self._send(200, out.encode("ascii"), "text/plain; charset=us-ascii",
                       {"Content-Disposition": 'attachment; filename="map.map"'})
        else:
            self._json(200, out)


class ViewServer(ThreadingHTTPServer):
    """A ``ThreadingHTTPServer`` holding the viewer's data; ``server_close`` waits for requests in flight.

    Attributes:
        data: the ``api.ViewData`` it serves.
        url: the page's address.
        log: whether to print one line per request to stderr.
    """

    # Handler threads are joined on close, so a stopped server leaves no thread behind.
    daemon_threads = False
    block_on_close = True

    def __init__(self, address: tuple[str, int], data: api.ViewData, log: bool = False, workers: int = 2):
        super().__init__(address, _Handler)
        self.data = data
        self.log = log
        self.static = _load_static()
        # Searches and predictions are CPU-bound: run a few at a time and let the other requests wait.
        self.compute = threading.BoundedSemaphore(workers)
        host, port = self.server_address[:2]
        self.loopback = is_loopback(host)
        self.url = f"http://{'[' + host + ']' if ':' in host else host}:{port}/"


    def handle_error(self, request, client_address) -> None:
        # A client that went away early (a closed tab, a reload mid-answer) is not an error of the viewer:
        # nothing to answer and no traceback in the terminal. Anything else is reported as before.
        if isinstance(sys.exc_info()[1], ConnectionError | TimeoutError):
            return
        super().handle_error(request, client_address)


def make_server(data: api.ViewData, host: str = "127.0.0.1", port: int = 8765, log: bool = False) -> ViewServer:
    """Bind a viewer (port 0 picks a free one); call ``serve_forever`` to serve.

    Example:
        >>> srv = make_server(api.ViewData(), port=0)
        >>> srv.url.startswith("http://127.0.0.1:")
        True
        >>> srv.server_close()
    """
    try:
        return ViewServer((host, port), data, log)
    except OSError as e:
        raise UPathError(f"cannot listen on {host}:{port}: {e.strerror or e}") from None


@contextlib.contextmanager
def running(data: api.ViewData, host: str = "127.0.0.1", port: int = 0) -> Iterator[ViewServer]:
    """A viewer serving from a background thread for the duration of a ``with`` block (tests, notebooks).

    Example:
        >>> import urllib.request, json
        >>> with running(api.ViewData()) as srv:
        ...     info = json.load(urllib.request.urlopen(srv.url + "api/info"))
        >>> "astar" in info["planners"]
        True
    """
    server = make_server(data, host, port)
    thread = threading.Thread(target=server.serve_forever, name="upathfinder-view", daemon=True)
    thread.start()
    try:
        yield server
    finally:
        server.shutdown()
        thread.join()
        server.server_close()
