"""A small threaded TCP service for the emulator: one listening port, one thread per client.

``TcpService(host, port, handler)``: ``handler(sock)`` runs on its own thread for each accepted
client and returns when the client is done. ``drop(down_s)`` closes every client connection
and, for ``down_s`` seconds, closes the listening socket too so connections are refused;
``refuse(down_s)`` only refuses new connections.
"""

from __future__ import annotations

import logging
import socket
import threading
import time
from typing import Callable

log = logging.getLogger(__name__)


class TcpService:
    def __init__(self, host: str, port: int, handler: Callable[[socket.socket], None],
                 name: str) -> None:
        self.host, self.port, self.handler, self.name = host, port, handler, name
        self._clients: set[socket.socket] = set()
        self._lock = threading.Lock()
        self._listener: socket.socket | None = None
        self._closed = False

    def start(self) -> None:
        """Bind and listen (raises OSError naming nothing: the caller names host and port)."""
        s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        s.bind((self.host, self.port))
        s.listen(8)
        self._listener = s
        threading.Thread(target=self._accept_loop, args=(s,), daemon=True,
                         name=f"{self.name}-accept").start()

    def _accept_loop(self, listener: socket.socket) -> None:
        while True:
            try:
                sock, _ = listener.accept()
            except OSError:
                return
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            with self._lock:
                self._clients.add(sock)
            threading.Thread(target=self._serve, args=(sock,), daemon=True,
                             name=f"{self.name}-client").start()

    def _serve(self, sock: socket.socket) -> None:
        try:
            self.handler(sock)
        except OSError:
            pass
        except Exception:  # a bug in a handler must not kill the emulator
            log.exception("%s: client handler failed", self.name)
        finally:
            with self._lock:
                self._clients.discard(sock)
            try:
                sock.close()
            except OSError:
                pass

    def close_clients(self) -> None:
        with self._lock:
            clients = list(self._clients)
        for c in clients:
            try:
                c.shutdown(socket.SHUT_RDWR)
            except OSError:
                pass
            try:
                c.close()
            except OSError:
                pass

    def drop(self, down_s: float) -> None:
        """Close all clients; refuse new connections for ``down_s`` seconds."""
        self.refuse(down_s)
        self.close_clients()

    def refuse(self, down_s: float) -> None:
        """Refuse new connections for ``down_s`` seconds; open connections stay."""
        if down_s > 0 and self._listener is not None:
            self._close_listener()
            def reopen() -> None:
                time.sleep(down_s)
                if not self._closed:
                    self.start()
            threading.Thread(target=reopen, daemon=True, name=f"{self.name}-reopen").start()

    def close(self) -> None:
        self._closed = True
        self._close_listener()
        self.close_clients()

    def _close_listener(self) -> None:
        s, self._listener = self._listener, None
        if s is None:
            return
        try:
            s.shutdown(socket.SHUT_RDWR)  # wakes the thread blocked in accept()
        except OSError:
            pass
        s.close()
