"""Byte transports the emulator serves on: a raw-mode pty (optionally symlinked) and a loopback TCP socket.

Each transport is driven by exactly one server thread: ``recv``/``send`` and the fd life cycle (disconnect,
reconnect, close) all happen in that thread, so no fd is closed under a blocked ``select``. Other threads ask
for a disconnect/reconnect through ``request`` and the thread carries it out at its next wake-up.
"""

from __future__ import annotations

import abc
import contextlib
import errno
import logging
import os
import queue
import select
import socket
import threading
import tty
from pathlib import Path

__all__ = ["PtyTransport", "SocketTransport", "Transport"]

logger = logging.getLogger(__name__)


class Transport(abc.ABC):
    """Common plumbing: a wake pipe and a request queue handled by the serving thread."""

    def __init__(self) -> None:
        self._wake_r, self._wake_w = os.pipe()
        os.set_blocking(self._wake_w, False)
        self._requests: queue.Queue[tuple[str, threading.Event]] = queue.Queue()
        self.connected = False

    @property
    @abc.abstractmethod
    def port(self) -> str:
        """What a driver opens to reach this transport."""

    def request(self, what: str, timeout: float = 2.0) -> None:
        """Ask the serving thread to ``disconnect`` or ``reconnect``; wait until it has."""
        done = threading.Event()
        self._requests.put((what, done))
        self.wake()
        if not done.wait(timeout):
            raise TimeoutError(f"emulator transport did not {what} within {timeout} s")

    def wake(self) -> None:
        with contextlib.suppress(OSError):
            os.write(self._wake_w, b"x")

    def _handle_requests(self) -> None:
        with contextlib.suppress(OSError):
            os.read(self._wake_r, 4096)
        while True:
            try:
                what, done = self._requests.get_nowait()
            except queue.Empty:
                return
            if what == "disconnect":
                self._disconnect()
            elif what == "reconnect":
                self._disconnect()
                self._connect()
            done.set()

    @abc.abstractmethod
    def recv(self, timeout: float) -> bytes:
        """Bytes that arrived within ``timeout`` s (possibly none)."""

    @abc.abstractmethod
    def send(self, data: bytes) -> None:
        """Write ``data`` to the peer."""

    @abc.abstractmethod
    def _connect(self) -> None:
        """(Re)open the link."""

    @abc.abstractmethod
    def _disconnect(self) -> None:
        """Drop the link, as an unplugged cable would."""

    def close(self) -> None:
        self._disconnect()
        for fd in (self._wake_r, self._wake_w):
            with contextlib.suppress(OSError):
                os.close(fd)


class PtyTransport(Transport):
    """A pty pair in raw mode; the driver opens the slave (or ``link``, a symlink to it)."""

    def __init__(self, link: str | os.PathLike[str] | None = None) -> None:
        super().__init__()
        self.link = Path(link) if link is not None else None
        self._master = -1
        self._slave = -1
        self.slave_name = ""
        self._connect()

    @property
    def port(self) -> str:
        return str(self.link) if self.link is not None else self.slave_name

    def _connect(self) -> None:
        master, slave = os.openpty()
        tty.setraw(slave)  # no echo, no line editing, no CR/LF mapping: binary frames pass untouched
        os.set_blocking(master, False)  # a reply nobody reads is dropped, as on a bus, instead of blocking
        self._master, self._slave = master, slave  # holding the slave keeps master reads alive between clients
        self.slave_name = os.ttyname(slave)
        if self.link is not None:
            if self.link.is_symlink() or self.link.exists():
                if not self.link.is_symlink():
                    raise FileExistsError(f"{self.link} exists and is not a symlink; refusing to replace it")
                self.link.unlink()
            self.link.symlink_to(self.slave_name)
        self.connected = True

    def _disconnect(self) -> None:
        # Closing both ends hangs the line up: the driver's next read or write fails with EIO.
        for fd in (self._master, self._slave):
            if fd >= 0:
                with contextlib.suppress(OSError):
                    os.close(fd)
        self._master = self._slave = -1
        self.connected = False

    def close(self) -> None:
        super().close()
        if self.link is not None and self.link.is_symlink():
            with contextlib.suppress(OSError):
                self.link.unlink()

    def recv(self, timeout: float) -> bytes:
        fds = [self._wake_r] if self._master < 0 else [self._master, self._wake_r]
        ready, _, _ = select.select(fds, [], [], timeout)
        if self._wake_r in ready:
            self._handle_requests()
            return b""
        if not ready or self._master < 0:
            return b""
        try:
            return os.read(self._master, 4096)
        except BlockingIOError:
            return b""
        except OSError as e:
            if e.errno == errno.EIO:
                return b""
            raise

    def send(self, data: bytes) -> None:
        if self._master < 0:
            return
        try:
            os.write(self._master, data)
        except (BlockingIOError, OSError) as e:
            logger.debug("pty reply dropped: %s", e)


class SocketTransport(Transport):
    """TCP on 127.0.0.1 only; one client at a time (a new client replaces the old). Port 0 picks a free port."""

    def __init__(self, port: int = 0) -> None:
        super().__init__()
        self._listen = socket.create_server(("127.0.0.1", port))
        self._listen.setblocking(False)
        self.tcp_port = self._listen.getsockname()[1]
        self._client: socket.socket | None = None
        self.connected = True

    @property
    def port(self) -> str:
        return f"socket://127.0.0.1:{self.tcp_port}"

    def _connect(self) -> None:
        self.connected = True  # the listening socket stays up; the driver reconnects by opening again

    def _disconnect(self) -> None:
        if self._client is not None:
            with contextlib.suppress(OSError):
                self._client.shutdown(socket.SHUT_RDWR)
            with contextlib.suppress(OSError):
                self._client.close()
            self._client = None

    def close(self) -> None:
        super().close()
        with contextlib.suppress(OSError):
            self._listen.close()

    def recv(self, timeout: float) -> bytes:
        fds: list[object] = [self._listen, self._wake_r]
        if self._client is not None:
            fds.append(self._client)
        ready, _, _ = select.select(fds, [], [], timeout)
        if self._wake_r in ready:
            self._handle_requests()
            return b""
        if self._listen in ready:
            try:
                conn, _ = self._listen.accept()
            except BlockingIOError:
                return b""
            self._disconnect()
            conn.setblocking(True)
            conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            self._client = conn
            return b""
        if self._client is not None and self._client in ready:
            try:
                data = self._client.recv(4096)
            except OSError:
                data = b""
            if not data:
                self._disconnect()
            return data
        return b""

    def send(self, data: bytes) -> None:
        if self._client is None:
            return
        try:
            self._client.sendall(data)
        except OSError as e:
            logger.debug("socket reply dropped: %s", e)
            self._disconnect()
