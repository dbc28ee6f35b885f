"""The explorer served: the page of :mod:`.explore` from a local HTTP server that sends each
slice when a slider moves and each clicked cell's gait, its path simulated then.

The server is the standard library's (``http.server``), bound to 127.0.0.1, a thread per
connection (one that sends nothing is dropped after 30 s) and one cell's path simulated at a
time: it serves one person's browser on their own machine. A request naming another host is
refused (a page elsewhere cannot reach it by renaming itself 127.0.0.1). Every answer is compressed (gzip) for
a browser that accepts it, so a 300 × 300 atlas's page and first slice travel in well under
2 MB.

Routes: ``/`` the page; ``/plotly.js`` Plotly's cartesian bundle; ``/slice?index=K,…`` one
slice's maps (:meth:`Atlas.slice`); ``/cell?branch=B&index=K,…&i=I&j=J`` one cell
(:meth:`Atlas.cell`). A malformed request gets status 400 with one line saying why.
"""

from __future__ import annotations

import gzip
import json
import logging
import signal
import sys
import threading
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Callable
from urllib.parse import parse_qs, urlsplit

from .explore import PLOTLY_JS, Atlas, page, selection

log = logging.getLogger(__name__)


def _ints(text: str, what: str) -> list[int]:
    try:
        return [int(t) for t in text.split(",")] if text else []
    except ValueError:
        raise ValueError(f"{what} = {text!r}: give whole numbers separated by commas") from None


def _one(query: dict, what: str) -> int:
    values = _ints(query.get(what, ""), what)
    if len(values) != 1:
        raise ValueError(f"{what} = {query.get(what, '')!r}: give one whole number")
    return values[0]


class _Handler(BaseHTTPRequestHandler):
    server: _Server
    timeout = 30  # s: a connection that sends nothing is dropped (one thread each)

    def do_GET(self):  # noqa: N802 (the standard library's name)
        url = urlsplit(self.path)
        query = {k: v[-1] for k, v in parse_qs(url.query).items()}
        atlas = self.server.atlas
        host = self.headers.get("Host", "")
        if host not in self.server.hosts:  # a page elsewhere that renamed itself 127.0.0.1
            self._send(f"Host {host!r} is not this server's\n".encode(),  # (DNS rebinding)
                       "text/plain; charset=utf-8", status=403)
            return
        try:
            if url.path == "/":
                self._send(self.server.page, "text/html; charset=utf-8")
            elif url.path == "/plotly.js":
                self._send(self.server.plotly, "text/javascript; charset=utf-8",
                           zipped=self.server.plotly_gz)
            elif url.path == "/slice":
                self._json(atlas.slice(_ints(query.get("index", ""), "index")))
            elif url.path == "/cell":
                i, j = _one(query, "i"), _one(query, "j")
                index = _ints(query.get("index", ""), "index")
                with self.server.computing:  # one path simulated at a time
                    cell = atlas.cell(query.get("branch", ""), index, i, j)
                self._json(cell)
            else:
                self._send(b"not found\n", "text/plain; charset=utf-8", status=404)
        except ValueError as e:  # a request that names no slice or cell of this atlas
            self._send(f"{e}\n".encode(), "text/plain; charset=utf-8", status=400)

    def _json(self, data) -> None:
        self._send(json.dumps(data, separators=(",", ":"), allow_nan=False).encode(),
                   "application/json")

    def _send(self, body: bytes, ctype: str, status: int = 200,
              zipped: bytes | None = None) -> None:
        encoded = "gzip" in self.headers.get("Accept-Encoding", "") and len(body) > 512
        if encoded:
            body = zipped or gzip.compress(body, 6)
        self.send_response(status)
        self.send_header("Content-Type", ctype)
        self.send_header("Content-Length", str(len(body)))
        self.send_header("Cache-Control", "no-store")
        if encoded:
            self.send_header("Content-Encoding", "gzip")
        self.end_headers()
        try:
            self.wfile.write(body)
        except ConnectionError:  # the browser left (a broken pipe, a reset): nothing to say
            pass

    def log_message(self, format, *args):  # the terminal shows the server's one line only
        pass


class _Server(ThreadingHTTPServer):
    daemon_threads = True

    def __init__(self, address, atlas: Atlas, at: dict | None):
        self.atlas = atlas
        self.computing = threading.Lock()
        meta = atlas.meta(selection(atlas.ds, atlas.names, at))
        self.page = page(meta, inline=False,
                         note="served: every clicked cell's path is simulated").encode()
        self.plotly = PLOTLY_JS.read_bytes()
        self.plotly_gz = gzip.compress(self.plotly, 9)
        super().__init__(address, _Handler)
        port = self.server_address[1]
        self.hosts = {f"127.0.0.1:{port}", f"localhost:{port}"}

    def handle_error(self, request, client_address):
        """A browser that hangs up mid-answer is no error of the server's; anything else is
        said in one line."""
        error = sys.exc_info()[1]
        if not isinstance(error, (ConnectionError, TimeoutError)):
            log.warning(f"a request from {client_address[0]} failed: {error!r}")


def serve(directory, *, at: dict | None = None, port: int = 0,
          ready: Callable[[str], object] | None = None) -> None:
    """Serve the explorer of an atlas on 127.0.0.1 until interrupted (Ctrl-C or SIGTERM).

    Parameters
    ----------
    directory : str or Path
        An atlas directory (it holds ``atlas.zarr``).
    at : dict, optional
        The slice the page opens at, as :func:`explore` takes it; the sliders move on.
    port : int, default 0
        The port; 0 takes a free one.
    ready : callable, optional
        Called with the page's address (a str) once the server listens.

    Raises
    ------
    ValueError
        No atlas in ``directory``, a damaged store, an ``at`` value not on its axis, a port
        outside 0 … 65535.
    OSError
        The port is taken or not allowed.
    """
    if isinstance(port, bool) or not isinstance(port, int) or not 0 <= port <= 65535:
        raise ValueError(f"port = {port!r}: give 0 (any free port) to 65535")
    atlas = Atlas(directory)
    server = _Server(("127.0.0.1", port), atlas, at)
    main = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGTERM, signal.default_int_handler) if main else None
    try:
        if ready is not None:
            ready(f"http://127.0.0.1:{server.server_address[1]}/")
        server.serve_forever()
    except KeyboardInterrupt:
        pass
    finally:
        if main:
            signal.signal(signal.SIGTERM, previous)
        server.server_close()
