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
import math
import re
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
MAX_PENDING_BYTES = MAX_MESSAGE  # body characters of partial messages kept per connection
MAX_PENDING_TOTAL = 16 * MAX_MESSAGE  # ... and by all the connections of this process together
MAX_CONNECTIONS = 32  # connections a server keeps at once (each has a reader thread)
MAX_DEPTH = 32  # nesting a JSON body may have
SEND_TIMEOUT = 5.0  # seconds a send may wait for a peer that does not read

_pending_total = [0]
_pending_lock = threading.Lock()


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


def _reject_constant(name: str) -> Any:
    raise ValueError(f"{name} is not a number this protocol carries")


_NESTING = re.compile(r'[\[\]{}"\\]')


def nesting(text: str) -> int:
    """How deeply ``text``'s JSON arrays and objects nest (brackets inside strings not counted)."""
    if text.count("[") + text.count("{") <= MAX_DEPTH:
        return 0  # cannot nest deeper than the limit: no scan needed
    depth = deepest = 0
    in_string = False
    escaped_at = -1  # the position of the character a backslash escapes
    for match in _NESTING.finditer(text):
        c = match.group()
        if in_string:
            if match.start() == escaped_at:
                continue
            if c == "\\":
                escaped_at = match.end()
            elif c == '"':
                in_string = False
            continue
        if c == '"':
            in_string = True
        elif c in "[{":
            depth += 1
            deepest = max(deepest, depth)
        elif c in "]}":
            depth -= 1
    return deepest


def load_json(text: str) -> Any:
    """``json.loads`` for what a peer sends: no NaN or infinities anywhere, at most :data:`MAX_DEPTH` levels deep
    (checked before parsing, so a hostile payload never reaches the parser's recursion).
    Raises ValueError."""
    if nesting(text) > MAX_DEPTH:
        raise ValueError(f"nested deeper than {MAX_DEPTH} levels")
    try:
        return json.loads(text, parse_constant=_reject_constant, parse_float=_finite_float)
    except RecursionError:
        raise ValueError("nested too deeply") from None


def _finite_float(text: str) -> float:
    value = float(text)
    if not math.isfinite(value):  # 1e999
        raise ValueError(f"{text[:40]} is not a finite number")
    return value


def finite(value: Any) -> bool:
    """A real, finite number (not a bool): what a coordinate, a time or a frame may be."""
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


class Decoder:
    """Bytes in, whole messages out; ``malformed`` counts what was dropped.

    Memory is bounded by design: at most :data:`MAX_MESSAGE` bytes without a terminator, and partial
    (multi-part) messages of at most :data:`MAX_PENDING` ids and :data:`MAX_PENDING_BYTES` body
    characters per connection, :data:`MAX_PENDING_TOTAL` in the whole process; the oldest partial
    message is dropped (counted) to make room.
    """

    def __init__(self) -> None:
        self.buffer = bytearray()
        self.partial: dict[str, list[dict[str, Any]]] = {}
        self.pending_bytes = 0
        self.malformed = 0

    def _drop_oldest(self) -> None:
        ident = next(iter(self.partial))
        self._forget(ident)
        self.malformed += 1

    def _forget(self, ident: str) -> None:
        size = sum(len(p["body"]) for p in self.partial.pop(ident))
        self.pending_bytes -= size
        with _pending_lock:
            _pending_total[0] -= size

    def release(self) -> None:
        """Give back what this connection's partial messages hold (it has closed)."""
        while self.partial:
            self._forget(next(iter(self.partial)))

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
            part = load_json(raw.decode("utf-8"))
            header, body, ident = part["header"], part["body"], part.get("id", "")
            seq, parts = part.get("seq", 0), part.get("parts", 1)
            if not (isinstance(header, str) and isinstance(body, str) and isinstance(ident, str)
                    and type(seq) is int and type(parts) is int and 0 <= seq < max(parts, 1) <= MAX_PARTS):
                raise ValueError
        except (ValueError, KeyError, TypeError, AttributeError, UnicodeDecodeError):
            self.malformed += 1
            return None
        if parts <= 1:
            return Message(header, body, ident)
        if len(body) > PART_BODY:  # the lab's parts carry at most PART_BODY characters
            self.malformed += 1
            return None
        if ident not in self.partial and len(self.partial) >= MAX_PENDING:
            self._drop_oldest()
        while self.partial and (self.pending_bytes + len(body) > MAX_PENDING_BYTES or
                                _pending_total[0] + len(body) > MAX_PENDING_TOTAL):
            self._drop_oldest()
        if _pending_total[0] + len(body) > MAX_PENDING_TOTAL:  # other connections hold it all
            self.malformed += 1
            return None
        pieces = self.partial.setdefault(ident, [])
        pieces.append({"seq": seq, "body": body, "parts": parts, "header": header})
        self.pending_bytes += len(body)
        with _pending_lock:
            _pending_total[0] += len(body)
        if len(pieces) < parts:
            return None
        self._forget(ident)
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

    def post(self, header: str, body: str = "", ident: str | None = None) -> str:
        """Send a message without waiting for its answer; returns its id (``ident``, or a new one)."""
        ident = ident or new_id()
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
            self.decoder.release()  # only this thread feeds the decoder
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


def listen(host: str, port: int, name: str, backlog: int = 16) -> socket.socket:
    """A listening socket on ``host:port`` (0: any free port), reusable at once after a crash (SO_REUSEADDR)."""
    listener = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        listener.bind((host, port))
    except OSError as exc:
        listener.close()
        raise WireError(f"{name}: cannot listen on {host}:{port}: {exc.strerror or exc}") from None
    listener.listen(backlog)
    return listener


class Server:
    """A tcp-messages server on ``host:port`` (port 0: any free one): routes, ``!subscribe``, broadcasts.

    ``routes[header](body, connection)`` returns the reply's value (None: no reply). Handlers run on the
    connection's reader thread, one message after another, so a connection's messages keep their order.
    At most ``max_connections`` are open at once; one more is closed as soon as it is accepted.
    """

    def __init__(self, host: str, port: int, routes: dict[str, Callable[[str, Connection], Any]],
                 on_disconnect: Callable[[Connection], None] | None = None, name: str = "server",
                 on_message: Callable[[Connection, Message], None] | None = None, max_connections: int = MAX_CONNECTIONS):
        self.routes = dict(routes)
        self.max_connections = max_connections
        self.turned_away = 0  # connections closed at once because max_connections were open
        self.on_message = on_message  # sees every message first (liveness)
        self.on_disconnect = on_disconnect
        self.name = name
        self.connections: set[Connection] = set()
        self.subscribers: set[Connection] = set()
        self.guard = threading.Lock()
        self.listener = listen(host, port, name)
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
            with self.guard:
                full = len(self.connections) >= self.max_connections
            if full:  # a reader thread per connection: their number is bounded, not the peer's choice
                self.turned_away += 1
                try:
                    sock.close()
                except OSError:
                    pass
                continue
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
