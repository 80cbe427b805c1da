"""Exceptions of the servobench client.

Every error the client raises is a ServobenchError with a ``code`` and a
``message``:

* the server's error replies keep the server's code (``bad_field``,
  ``unknown_job``, ``scenario_invalid``, ... server/PROTOCOL.md, "Errors");
* :class:`JobFailed`: a job that ended without metrics, ``code`` is its
  state (``failed``, ``cancelled``, ``interrupted``);
* :class:`ProtocolError` (code ``protocol_error``): the server sent something
  that is not the protocol (not JSON, not an object, a missing field);
* :class:`ConnectionClosed` (code ``connection_closed``, also a
  ``ConnectionError``) and :class:`Timeout` (code ``client_timeout``, also a
  ``TimeoutError``): the connection, not the server, failed.
"""

from __future__ import annotations

from typing import Any, Optional


class ServobenchError(Exception):
    """An error reply of the server, or a failure of the client's connection."""

    def __init__(self, code: str, message: str, request_id: Any = None) -> None:
        super().__init__(f"{message} ({code})")
        self.code = code
        self.message = message
        self.request_id = request_id

    @classmethod
    def from_reply(cls, reply: dict) -> "ServobenchError":
        code = reply.get("code")
        message = reply.get("message")
        return cls(code if isinstance(code, str) else "internal",
                   message if isinstance(message, str) else "error reply without a message",
                   reply.get("id"))


class ProtocolError(ServobenchError):
    """The server sent a message the protocol does not allow."""

    def __init__(self, message: str) -> None:
        super().__init__("protocol_error", message)


class ConnectionClosed(ServobenchError, ConnectionError):
    """The connection to the server is gone (closed by it, or a socket error)."""

    def __init__(self, message: str) -> None:
        ServobenchError.__init__(self, "connection_closed", message)


class Timeout(ServobenchError, TimeoutError):
    """No message from the server within the client's timeout."""

    def __init__(self, message: str) -> None:
        ServobenchError.__init__(self, "client_timeout", message)


class JobFailed(ServobenchError):
    """A job ended without metrics: ``code`` and ``state`` are its final state."""

    def __init__(self, job_id: str, state: str, error: Optional[str]) -> None:
        super().__init__(state, f"job {job_id} {state}" + (f": {error}" if error else ""))
        self.job_id = job_id
        self.state = state
        self.error = error
