"""The lab's ``tcp-messages`` protocol, written afresh: framing, a client with timeouts, a small server.

A message is ``{"header", "body", "id"}`` with ``body`` a string (often a JSON document). On the wire it
travels as parts ``{"header", "body", "id", "seq", "parts"}`` of at most :data:`PART_BODY` body
characters, each part a JSON object followed by a NUL byte. A reply carries the request's ``id`` and
the header ``<header>_response``; its body is ``"success"``, ``"fail"`` or JSON. A subscribed client
(``!subscribe``) also receives the server's broadcasts.

Why not the lab's own client: it polls every socket with a 1 ms timeout, starts a thread per message,
and a zero timeout means "wait forever" (docs/habitat.md lists the defects). Here one reader thread per
connection splits the byte stream on NUL (a part may arrive in pieces), every request has a timeout,
a send that the peer does not read within :data:`SEND_TIMEOUT` closes the connection, and anything
that is not a well-formed part is counted and dropped, never executed.
"""

from __future__ import annotations

import json
import socket
import threading
import time
import uuid
from dataclasses import dataclass
from typing import Any, Callable

PART_BODY = 1024
MAX_MESSAGE = 1 << 20  # bytes a message (all its parts) may take before it is dropped
MAX_PARTS = MAX_MESSAGE // PART_BODY
MAX_PENDING = 64  # partial messages kept per connection
SEND_TIMEOUT = 5.0  # seconds a send may wait for a peer that does not read


class WireError(ConnectionError):
    """A connection that cannot be made or has gone; a request without an answer in time."""


@dataclass(frozen=True)
class Message:
    header: str
    body: str = ""
    id: str = ""


def new_id() -> str:
    return str(uuid.uuid1())


def encode(message: Message) -> bytes:
    """The NUL-terminated parts of ``message``."""
    body = message.body
    parts = len(body) // PART_BODY + 1  # the lab's rule: a body of exactly 1024 characters takes two parts
    out = bytearray()
    for seq in range(parts):
        part = {"header": message.header, "body": body[seq * PART_BODY:(seq + 1) * PART_BODY],
                "id": message.id, "seq": seq, "parts": parts}
        out += json.dumps(part, separators=(",", ":")).encode() + b"\0"
    return bytes(out)


class Decoder:
    """Bytes in, whole messages out; ``malformed`` counts what was dropped."""

    def __init__(self) -> None:
        self.buffer = bytearray()
        self.partial: dict[str, list[dict[str, Any]]] = {}
        self.malformed = 0

    def feed(self, data: bytes) -> list[Message]:
        self.buffer += data
        out: list[Message] = []
        while True:
            end = self.buffer.find(b"\0")
            if end < 0:
                if len(self.buffer) > MAX_MESSAGE:
                    self.buffer.clear()  # no terminator in sight: not this protocol
                    self.malformed += 1
                break
            raw = bytes(self.buffer[:end])
            del self.buffer[:end + 1]
            if not raw:
                continue
            message = self._part(raw)
            if message is not None:
                out.append(message)
        return out

    def _part(self, raw: bytes) -> Message | None:
        try:
            part = json.loads(raw.decode("utf-8"))
            header, body, ident = part["header"], part["body"], part.get("id", "")
            seq, parts = part.get("seq", 0), part.get("parts", 1)
            if not (isinstance(header, str) and isinstance(body, str) and isinstance(ident, str)
                    and type(seq) is int and type(parts) is int and 0 <= seq < max(parts, 1) <= MAX_PARTS):
                raise ValueError
        except (ValueError, KeyError, TypeError, UnicodeDecodeError, RecursionError):
            self.malformed += 1
            return None
        if parts <= 1:
            return Message(header, body, ident)
        pieces = self.partial.setdefault(ident, [])
        pieces.append({"seq": seq, "body": body, "parts": parts, "header": header})
        if len(self.partial) > MAX_PENDING:
            self.partial.pop(next(iter(self.partial)))
            self.malformed += 1
        if len(pieces) < parts:
            return None
        del self.partial[ident]
        pieces.sort(key=lambda p: p["seq"])
        if [p["seq"] for p in pieces] != list(range(parts)):
            self.malformed += 1
            return None
        return Message(header, "".join(p["body"] for p in pieces), ident)


class Connection:
    """One tcp-messages connection: a reader thread, requests with timeouts, and ``on_message`` for the rest.

    ``on_message(message)`` runs on the reader thread for every message that is not a reply to a request
    of ours (broadcasts, or requests when this end serves); ``on_close()`` once the link is gone.
    """

    def __init__(self, sock: socket.socket, on_message: Callable[[Message], None] | None = None,
                 on_close: Callable[[], None] | None = None, name: str = "tcp-messages", start: bool = True,
                 send_timeout: float = SEND_TIMEOUT):
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        # a peer that stops reading must not block a sender forever: a send that cannot finish in
        # send_timeout closes the connection (reads just wake up that often and go on waiting)
        sock.settimeout(send_timeout)
        self.sock = sock
        self.on_message = on_message
        self.on_close = on_close
        self.decoder = Decoder()
        self.lock = threading.Lock()  # guards waiting
        self.send_lock = threading.Lock()  # one message's parts go out together
        self.waiting: dict[str, list[Any]] = {}
        self.closed = threading.Event()
        self.reader = threading.Thread(target=self._read, name=name, daemon=True)
        if start:
            self.reader.start()

    def start(self) -> None:
        """Start reading (for a connection made with ``start=False``)."""
        self.reader.start()

    @classmethod
    def connect(cls, host: str, port: int, timeout: float, **kwargs: Any) -> "Connection":
        try:
            sock = socket.create_connection((host, port), timeout=timeout)
        except OSError as exc:
            raise WireError(f"cannot connect to {host}:{port}: {exc.strerror or exc}") from None
        return cls(sock, **kwargs)

    @property
    def malformed(self) -> int:
        return self.decoder.malformed

    def send(self, message: Message) -> None:
        data = encode(message)
        failure = None
        with self.send_lock:
            if self.closed.is_set():
                raise WireError("connection closed")
            try:
                self.sock.sendall(data)
            except OSError as exc:  # socket.timeout included: the peer stopped reading
                failure = exc
        if failure is not None:
            self._shut()
            raise WireError(f"send failed: {failure or 'timed out'}")

    def post(self, header: str, body: str = "") -> str:
        """Send a message without waiting for its answer; returns its id."""
        ident = new_id()
        self.send(Message(header, body, ident))
        return ident

    def request(self, header: str, body: str = "", timeout: float = 1.0) -> Message:
        """Send and wait at most ``timeout`` seconds for the reply (:class:`WireError` if none)."""
        ident = new_id()
        slot: list[Any] = [threading.Event(), None]
        with self.lock:
            self.waiting[ident] = slot
        try:
            self.send(Message(header, body, ident))
            if not slot[0].wait(timeout) or slot[1] is None:
                raise WireError("connection closed" if self.closed.is_set() else f"no answer to {header!r} within {timeout:g} s")
            return slot[1]
        finally:
            with self.lock:
                self.waiting.pop(ident, None)

    def _read(self) -> None:
        try:
            while True:
                try:
                    data = self.sock.recv(65536)
                except socket.timeout:
                    continue
                if not data:
                    break
                for message in self.decoder.feed(data):
                    with self.lock:
                        slot = self.waiting.get(message.id) if message.id else None
                    if slot is not None and message.header.endswith("_response"):
                        slot[1] = message
                        slot[0].set()
                    elif self.on_message is not None:
                        self.on_message(message)
        except OSError:
            pass
        finally:
            self._shut()

    def _shut(self) -> None:
        if self.closed.is_set():
            return
        self.closed.set()
        try:
            self.sock.shutdown(socket.SHUT_RDWR)
        except OSError:
            pass
        self.sock.close()
        with self.lock:
            for slot in self.waiting.values():
                slot[0].set()
        if self.on_close is not None:
            self.on_close()

    def close(self) -> None:
        self._shut()


def reply_body(value: Any) -> str:
    """How the lab's servers answer: True/False as success/fail, objects as JSON, strings as they are."""
    if isinstance(value, bool):
        return "success" if value else "fail"
    if isinstance(value, str):
        return value
    return json.dumps(value, separators=(",", ":"))


class Server:
    """A tcp-messages server on ``host:port`` (port 0: any free one): routes, ``!subscribe``, broadcasts.

    ``routes[header](body, connection)`` returns the reply's value (None: no reply). Handlers run on the
    connection's reader thread, one message after another, so a connection's messages keep their order.
    """

    def __init__(self, host: str, port: int, routes: dict[str, Callable[[str, Connection], Any]],
                 on_disconnect: Callable[[Connection], None] | None = None, name: str = "server",
                 on_message: Callable[[Connection, Message], None] | None = None):
        self.routes = dict(routes)
        self.on_message = on_message  # sees every message first (liveness)
        self.on_disconnect = on_disconnect
        self.name = name
        self.connections: set[Connection] = set()
        self.subscribers: set[Connection] = set()
        self.guard = threading.Lock()
        self.listener = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self.listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            self.listener.bind((host, port))
        except OSError as exc:
            self.listener.close()
            raise WireError(f"{name}: cannot listen on {host}:{port}: {exc.strerror or exc}") from None
        self.listener.listen(16)
        self.port = self.listener.getsockname()[1]
        self.running = True
        self.acceptor = threading.Thread(target=self._accept, name=f"{name}-accept", daemon=True)
        self.acceptor.start()

    def _accept(self) -> None:
        while self.running:
            try:
                sock, _ = self.listener.accept()
            except OSError:
                break
            holder: list[Connection] = []
            conn = Connection(sock, on_message=lambda m, h=holder: self._route(h[0], m),
                              on_close=lambda h=holder: self._closed(h), name=f"{self.name}-conn", start=False)
            holder.append(conn)
            with self.guard:
                self.connections.add(conn)
            conn.start()

    def _closed(self, holder: list[Connection]) -> None:
        if not holder:
            return
        conn = holder[0]
        with self.guard:
            known = conn in self.connections
            self.connections.discard(conn)
            self.subscribers.discard(conn)
        if known and self.on_disconnect is not None and self.running:
            self.on_disconnect(conn)

    def _route(self, conn: Connection, message: Message) -> None:
        header = message.header
        if self.on_message is not None:
            self.on_message(conn, message)
        if header == "!subscribe" or header == "!unsubscribe":
            with self.guard:
                (self.subscribers.add if header == "!subscribe" else self.subscribers.discard)(conn)
            value: Any = True
        elif header == "!ping":
            value = True
        elif header == "!manifest":
            value = [{"pattern": h, "route_type": "Body", "parameters": []} for h in self.routes]
        elif header in self.routes:
            try:
                value = self.routes[header](message.body, conn)
            except (ValueError, KeyError, TypeError):
                value = False  # a body this route cannot read: "fail", as the lab's servers answer
        else:
            return
        if value is None:
            return
        try:
            conn.send(Message(f"{header}_response", reply_body(value), message.id))
        except WireError:
            pass

    def broadcast(self, header: str, body: str) -> None:
        with self.guard:
            targets = list(self.subscribers)
        message = Message(header, body, new_id())
        for conn in targets:
            try:
                conn.send(message)
            except WireError:
                pass

    def close(self) -> None:
        self.running = False
        try:
            self.listener.shutdown(socket.SHUT_RDWR)  # wakes the blocked accept(); close() alone would not
        except OSError:
            pass
        try:
            self.listener.close()
        except OSError:
            pass
        self.acceptor.join(timeout=1.0)
        with self.guard:
            conns = list(self.connections)
            self.connections.clear()
            self.subscribers.clear()
        for conn in conns:
            conn.close()


def wait_for_port(host: str, port: int, timeout: float) -> bool:
    """True once something accepts connections on ``host:port`` (tried every 50 ms for ``timeout`` s)."""
    give_up = time.monotonic() + timeout
    while True:
        try:
            with socket.create_connection((host, port), timeout=0.5):
                return True
        except OSError:
            if time.monotonic() >= give_up:
                return False
            time.sleep(0.05)
