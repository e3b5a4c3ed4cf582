"""The live view: the viewer's page served while a run plays, fed by server-sent events.

:class:`LiveView` is an :class:`hexplan.agent.EpisodeLog` listener. Each record the agent writes is
turned into page events (:class:`hexplan.view.data.PageData`) and encoded in the agent's thread,
between two decisions (a few tens of microseconds, outside the timed decision), and appended to a list;
the server's threads (a stdlib ``ThreadingHTTPServer``) only copy encoded events to the browsers,
in socket writes that release the GIL, so a browser attached does not slow the planner down.

``GET /`` is the page (with no data: it asks ``GET /events`` for everything from the run header on);
``GET /events`` is a ``text/event-stream`` that sends every event kept, then each new one as it
comes; the last is ``closed``, after which the page stops listening. Only the run header and the
last :attr:`LiveView.keep` episodes are kept, so a long run's memory stays bounded. The server binds
127.0.0.1 unless told otherwise.
"""

from __future__ import annotations

import json
import threading
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Any

from hexplan.errors import InputError
from hexplan.view.data import PageData
from hexplan.view.page import page_html

#: Seconds between keep-alive comments on an idle event stream (a closed browser is then noticed).
HEARTBEAT_S = 10.0


class LiveView:
    """The page of a running agent on ``http://host:port/`` (``port`` 0: any free port; see :attr:`url`).

    Feed it records with :meth:`publish` (an ``EpisodeLog`` listener); :meth:`close` ends every event
    stream with ``closed`` and stops the server.
    """

    def __init__(self, host: str = "127.0.0.1", port: int = 0, source: str = "live run", keep: int = 50):
        self.keep = keep
        self._page = PageData(source=source, live=True)
        self._events: list[tuple[int, Any, bytes]] = []  # (sequence number, episode or None, encoded event)
        self._next = 0
        self._episodes: list[Any] = []  # those kept, oldest first
        self._closed = False
        self.error: str | None = None  # why publishing stopped, if it did
        self._changed = threading.Condition()
        self._html = page_html(self._page.to_dict()).encode("utf-8")
        try:
            self._server = ThreadingHTTPServer((host, port), _handler(self))
        except OSError as exc:
            raise InputError(f"--view: cannot serve on {host}:{port}: {exc.strerror or exc}") from None
        self._server.daemon_threads = True
        self._thread = threading.Thread(target=self._server.serve_forever, name="hexplan-view", daemon=True)
        self._thread.start()

    @property
    def url(self) -> str:
        host, port = self._server.server_address[:2]
        return f"http://{host}:{port}/"

    # -- the agent's side --------------------------------------------------------------------------

    def publish(self, record: dict[str, Any]) -> None:
        """Take one log record: its page events are encoded and queued for the browsers.

        Never raises: a viewer must not stop a run. A failure ends the live feed (the page says why)
        and is kept in :attr:`error` for the command to report.
        """
        if self.error is not None:
            return
        try:
            events = self._page.add(record)
            encoded = [(e.get("episode", e.get("index")) if e["kind"] in ("episode", "step", "end") else None,
                        json.dumps(e, separators=(",", ":")).encode("utf-8")) for e in events]
        except Exception as exc:  # noqa: BLE001 (any bug of the page's data: the run goes on without its view)
            self.error = f"{type(exc).__name__}: {exc}"
            encoded = [(None, json.dumps({"kind": "note", "text": f"the live view stopped: {self.error}"}).encode("utf-8"))]
        if not encoded:
            return
        with self._changed:
            for episode, data in encoded:
                if episode is not None and episode not in self._episodes:
                    self._episodes.append(episode)
                    self._forget_old()
                self._events.append((self._next, episode, data))
                self._next += 1
            self._changed.notify_all()

    def _forget_old(self) -> None:
        """Drop the events of the episodes beyond the last :attr:`keep` (the page data too)."""
        while len(self._episodes) > self.keep:
            gone = self._episodes.pop(0)
            self._events = [e for e in self._events if e[1] != gone]
            self._page.episodes.pop(gone, None)

    def close(self) -> None:
        """Send ``closed`` to every browser, then stop serving (waits a moment for the streams to drain)."""
        if self._closed:
            return
        with self._changed:
            self._events.append((self._next, None, json.dumps({"kind": "closed"}).encode("utf-8")))
            self._next += 1
            self._closed = True
            self._changed.notify_all()
        self._server.shutdown()
        self._server.server_close()
        self._thread.join(timeout=2.0)

    def __enter__(self) -> "LiveView":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- the server's side -------------------------------------------------------------------------

    def _after(self, cursor: int, timeout: float) -> tuple[list[tuple[int, Any, bytes]], bool]:
        """Events numbered ``cursor`` and up (waiting up to ``timeout`` s for one), and whether the view is closed."""
        with self._changed:
            if not self._closed and (not self._events or self._events[-1][0] < cursor):
                self._changed.wait(timeout)
            return [e for e in self._events if e[0] >= cursor], self._closed


def _handler(view: LiveView) -> type[BaseHTTPRequestHandler]:
    class Handler(BaseHTTPRequestHandler):
        server_version = "hexplan-view"

        def log_message(self, format: str, *args: Any) -> None:  # no request log on the run's stderr
            pass

        def do_GET(self) -> None:
            path = self.path.split("?", 1)[0]
            if path in ("/", "/index.html"):
                self._send(HTTPStatus.OK, "text/html; charset=utf-8", view._html)
            elif path == "/events":
                self._stream()
            else:
                self._send(HTTPStatus.NOT_FOUND, "text/plain; charset=utf-8", b"not found\n")

        def _send(self, status: HTTPStatus, kind: str, body: bytes) -> None:
            self.send_response(status)
            self.send_header("Content-Type", kind)
            self.send_header("Content-Length", str(len(body)))
            self.send_header("Cache-Control", "no-store")
            self.end_headers()
            self.wfile.write(body)

        def _stream(self) -> None:
            self.send_response(HTTPStatus.OK)
            self.send_header("Content-Type", "text/event-stream")
            self.send_header("Cache-Control", "no-store")
            self.end_headers()
            last = self.headers.get("Last-Event-ID", "")
            cursor = int(last) + 1 if last.isdigit() else 0
            try:
                while True:
                    events, closed = view._after(cursor, HEARTBEAT_S)
                    chunk = b"".join(b"id: %d\ndata: %s\n\n" % (n, data) for n, _, data in events)
                    self.wfile.write(chunk or b": keep-alive\n\n")
                    self.wfile.flush()
                    if events:
                        cursor = events[-1][0] + 1
                    if closed and cursor >= view._next:
                        return
            except (BrokenPipeError, ConnectionResetError):  # the browser went away
                return

    return Handler
