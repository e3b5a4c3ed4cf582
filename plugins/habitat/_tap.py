"""A TCP relay that notes when tcp-messages parts pass it: the bench's clock outside the agent's process.

``hexplan bench habitat`` puts one between the tracking service and the agent (when each prey frame
is handed to the agent), one between the agent and the guard (when each destination leaves the
agent), and one between the guard and the prey controller (when the guard has passed it on). All
three run in the bench's process, so their times are on one clock and none is the agent's own.
"""

from __future__ import annotations

import socket
import threading
import time
from typing import Callable

from hexplan_plugins.habitat._wire import MAX_MESSAGE, listen, load_json

#: ``note(part, nanoseconds)`` for every whole part that went one way (``part``: the decoded part)
Note = Callable[[dict, int], None]


class Tap:
    """Listens on ``port`` (0: any) and relays each connection to ``upstream``; parts going *down*
    (upstream -> client) go to ``down``, parts going *up* to ``up``, each with the time they reached the relay
    (they are passed on at once)."""

    def __init__(self, upstream: int, port: int = 0, down: Note | None = None, up: Note | None = None, host: str = "127.0.0.1"):
        self.host, self.upstream = host, upstream
        self.down, self.up = down, up
        self.listener = listen(host, port, "tap", backlog=8)
        self.port = self.listener.getsockname()[1]
        self.running = True
        self.sockets: list[socket.socket] = []
        threading.Thread(target=self._accept, name="tap-accept", daemon=True).start()

    def _accept(self) -> None:
        while self.running:
            try:
                client, _ = self.listener.accept()
            except OSError:
                return
            try:
                server = socket.create_connection((self.host, self.upstream), timeout=5.0)
            except OSError:
                client.close()
                continue
            for s in (client, server):
                s.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
                s.settimeout(None)
            self.sockets += [client, server]
            threading.Thread(target=self._pump, args=(server, client, self.down), name="tap-down", daemon=True).start()
            threading.Thread(target=self._pump, args=(client, server, self.up), name="tap-up", daemon=True).start()

    @staticmethod
    def _pump(source: socket.socket, target: socket.socket, note: Note | None) -> None:
        pending = bytearray()
        try:
            while True:
                data = source.recv(65536)
                passed = time.perf_counter_ns()  # before passing it on: a thread switch after sendall must not count
                if not data:
                    break
                target.sendall(data)
                if note is None:
                    continue
                pending += data
                while True:
                    end = pending.find(b"\0")
                    if end < 0:
                        if len(pending) > MAX_MESSAGE:
                            pending.clear()
                        break
                    raw = bytes(pending[:end])
                    del pending[:end + 1]
                    try:
                        part = load_json(raw.decode("utf-8"))
                    except (ValueError, UnicodeDecodeError):
                        continue
                    if isinstance(part, dict):
                        note(part, passed)
        except OSError:
            pass
        finally:
            for s in (source, target):
                try:
                    s.shutdown(socket.SHUT_RDWR)
                except OSError:
                    pass

    def close(self) -> None:
        self.running = False
        try:
            self.listener.shutdown(socket.SHUT_RDWR)
        except OSError:
            pass
        self.listener.close()
        for s in self.sockets:
            try:
                s.close()
            except OSError:
                pass
