"""Newline-delimited JSON over one TCP socket (server/PROTOCOL.md, "Framing")."""

from __future__ import annotations

import json
import math
import socket
import time
from typing import Optional

from .errors import ConnectionClosed, ProtocolError, Timeout

# Larger than any reply the server sends (a Monte Carlo summary of many
# variants is the biggest); a longer line means the stream is not ours.
DEFAULT_MAX_LINE_BYTES = 256 * 1024 * 1024


def encode(message: dict) -> bytes:
    """One request line: compact JSON, UTF-8, ``\\n``. NaN/Inf are refused
    (they are not JSON) with ValueError."""
    return json.dumps(message, separators=(",", ":"), ensure_ascii=False, allow_nan=False).encode("utf-8") + b"\n"


def _reject_constant(name: str) -> float:
    raise ValueError(f"not JSON: {name}")


def decode(line: bytes) -> dict:
    """One server line -> a JSON object; ProtocolError for anything else."""
    try:
        text = line.decode("utf-8")
    except UnicodeDecodeError as e:
        raise ProtocolError(f"the server sent invalid UTF-8: {e}") from None
    try:
        value = json.loads(text, parse_constant=_reject_constant)
    except ValueError as e:
        raise ProtocolError(f"the server sent a line that is not JSON: {e}: {text[:200]!r}") from None
    if not isinstance(value, dict):
        raise ProtocolError(f"the server sent a JSON {type(value).__name__}, not an object: {text[:200]!r}")
    if not isinstance(value.get("type"), str):
        raise ProtocolError(f"the server sent a message without a string \"type\": {text[:200]!r}")
    return value


class Connection:
    """A socket with line framing. Not thread-safe: one reader at a time."""

    def __init__(self, sock: socket.socket, max_line_bytes: int = DEFAULT_MAX_LINE_BYTES) -> None:
        self._sock = sock
        self._buffer = bytearray()
        self._scan_from = 0
        self._max_line_bytes = max_line_bytes
        self._closed_reason: Optional[str] = None

    @classmethod
    def open(cls, host: str, port: int, connect_timeout: Optional[float] = 30.0,
             max_line_bytes: int = DEFAULT_MAX_LINE_BYTES) -> "Connection":
        try:
            sock = socket.create_connection((host, port), timeout=connect_timeout)
        except socket.timeout:
            raise Timeout(f"cannot connect to {host}:{port}: no answer within {connect_timeout} s") from None
        except OSError as e:
            raise ConnectionClosed(f"cannot connect to {host}:{port}: {e.strerror or e}") from None
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)  # lockstep: one small line per tick
        return cls(sock, max_line_bytes)

    @property
    def closed(self) -> bool:
        return self._closed_reason is not None

    def close(self) -> None:
        if self._closed_reason is None:
            self._closed_reason = "the connection was closed by the client"
        try:
            self._sock.close()
        except OSError:
            pass

    def send(self, message: dict) -> None:
        if self._closed_reason is not None:
            raise ConnectionClosed(self._closed_reason)
        data = encode(message)
        try:
            self._sock.settimeout(None)
            self._sock.sendall(data)
        except OSError as e:
            self._fail(f"send failed: {e.strerror or e}")

    def read(self, timeout: Optional[float] = None) -> dict:
        """The next message; Timeout after ``timeout`` seconds (None: wait forever)."""
        deadline = None if timeout is None else time.monotonic() + timeout
        while True:
            line = self._pop_line()
            if line is not None:
                if line.strip() == b"":
                    continue
                return decode(line)
            if self._closed_reason is not None:
                raise ConnectionClosed(self._closed_reason)
            remaining = None
            if deadline is not None:
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    raise Timeout(f"no message from the server within {timeout:g} s")
            try:
                self._sock.settimeout(remaining)
                chunk = self._sock.recv(1 << 16)
            except socket.timeout:
                continue  # the deadline check above raises
            except OSError as e:
                self._fail(f"read failed: {e.strerror or e}")
            if not chunk:
                self._fail("the server closed the connection")
            self._buffer += chunk

    def _pop_line(self) -> Optional[bytes]:
        end = self._buffer.find(b"\n", self._scan_from)
        if end < 0:
            self._scan_from = len(self._buffer)
            if len(self._buffer) > self._max_line_bytes:
                self._fail(f"the server sent a line longer than {self._max_line_bytes} bytes")
            return None
        line = bytes(self._buffer[:end])
        del self._buffer[:end + 1]
        self._scan_from = 0
        if line.endswith(b"\r"):
            line = line[:-1]
        if len(line) > self._max_line_bytes:
            self._fail(f"the server sent a line longer than {self._max_line_bytes} bytes")
        return line

    def _fail(self, reason: str) -> None:
        if self._closed_reason is None:
            self._closed_reason = reason
        try:
            self._sock.close()
        except OSError:
            pass
        raise ConnectionClosed(reason)


def finite_numbers(values, count: int, what: str) -> list:
    """``values`` as a list of ``count`` finite floats (ValueError otherwise)."""
    try:
        out = [float(v) for v in values]
    except (TypeError, ValueError) as e:
        raise ValueError(f"{what}: expected {count} numbers, got {values!r} ({e})") from None
    if len(out) != count:
        raise ValueError(f"{what}: expected {count} numbers, got {len(out)}")
    for i, v in enumerate(out):
        if not math.isfinite(v):
            raise ValueError(f"{what}[{i}]: must be finite, got {v}")
    return out
