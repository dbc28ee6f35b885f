"""The explorer served: the page of :mod:`.explore` from a local HTTP server that sends each
slice when a slider moves and each clicked cell's gait, its path simulated then.

The server is the standard library's (``http.server``), bound to 127.0.0.1 and answering one
request at a time: it serves one person's browser on their own machine, and a cell's path
(a few milliseconds of strides) is the longest answer. Every answer is compressed (gzip) for
a browser that accepts it, so a 300 × 300 atlas's page and first slice travel in well under
2 MB.

Routes: ``/`` the page; ``/plotly.js`` Plotly's cartesian bundle; ``/slice?index=K,…`` one
slice's maps (:meth:`Atlas.slice`); ``/cell?branch=B&index=K,…&i=I&j=J`` one cell
(:meth:`Atlas.cell`). A malformed request gets status 400 with one line saying why.
"""

from __future__ import annotations

import gzip
import json
import signal
import threading
from http.server import BaseHTTPRequestHandler, HTTPServer
from urllib.parse import parse_qs, urlsplit

from .explore import PLOTLY_JS, Atlas, page, selection


def _ints(text: str, what: str) -> list[int]:
    try:
        return [int(t) for t in text.split(",")] if text else []
    except ValueError:
        raise ValueError(f"{what} = {text!r}: give whole numbers separated by commas") from None


class _Handler(BaseHTTPRequestHandler):
    server: _Server

    def do_GET(self):  # noqa: N802 (the standard library's name)
        url = urlsplit(self.path)
        query = {k: v[-1] for k, v in parse_qs(url.query).items()}
        atlas = self.server.atlas
        try:
            if url.path == "/":
                self._send(self.server.page, "text/html; charset=utf-8")
            elif url.path == "/plotly.js":
                self._send(self.server.plotly, "text/javascript; charset=utf-8",
                           zipped=self.server.plotly_gz)
            elif url.path == "/slice":
                self._json(atlas.slice(_ints(query.get("index", ""), "index")))
            elif url.path == "/cell":
                [i], [j] = _ints(query.get("i", ""), "i"), _ints(query.get("j", ""), "j")
                self._json(atlas.cell(query.get("branch", ""), _ints(query.get("index", ""),
                                                                     "index"), i, j))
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
        self.wfile.write(body)

    def log_message(self, format, *args):  # the terminal shows the server's one line only
        pass


class _Server(HTTPServer):
    def __init__(self, address, atlas: Atlas, at: dict | None):
        self.atlas = atlas
        meta = atlas.meta(selection(atlas.ds, atlas.names, at))
        self.page = page(meta, inline=False,
                         note="served: every clicked cell's path is simulated").encode()
        self.plotly = PLOTLY_JS.read_bytes()
        self.plotly_gz = gzip.compress(self.plotly, 9)
        super().__init__(address, _Handler)


def serve(directory, *, at: dict | None = None, port: int = 0, ready=None) -> None:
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
        Called with the page's address once the server listens.

    Raises
    ------
    ValueError
        No atlas in ``directory``, a damaged store, an ``at`` value not on its axis.
    OSError
        The port is taken or not allowed.
    """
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
