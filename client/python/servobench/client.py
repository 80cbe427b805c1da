"""The servobench protocol client (server/PROTOCOL.md).

One :class:`Client` is one TCP connection. It is synchronous and not
thread-safe (use one Client per thread). Replies are matched to requests by
``id``; the events of submitted jobs (progress, the lockstep messages,
the final result) that arrive while the client waits for something else are
queued on their :class:`Job` and handed out in order.
"""

from __future__ import annotations

import collections
import itertools
import os
import time
from dataclasses import dataclass
from typing import Any, Callable, Deque, Dict, Iterator, List, Optional, Union

from . import __version__
from ._wire import Connection, DEFAULT_MAX_LINE_BYTES, finite_numbers
from .errors import ConnectionClosed, JobFailed, ProtocolError, ServobenchError, Timeout

PROTOCOL_VERSION = 1
DEFAULT_PORT = 7878

# Event types that belong to a job (routed to it by job_id or by the id of
# the request that started or attached it).
_JOB_EVENTS = ("progress", "result", "controller_start", "observe")

# Error codes after which the server closes the connection.
_CLOSING_CODES = ("line_too_long", "unauthorized", "timeout")


@dataclass
class Progress:
    """A ``progress`` event: ``done`` of ``total`` ticks (a run) or trials (Monte Carlo)."""
    job_id: str
    done: int
    total: int
    unit: str

    @property
    def fraction(self) -> float:
        return self.done / self.total if self.total > 0 else 0.0


@dataclass
class JobResult:
    """A ``result`` reply or event: ``metrics`` is the metrics JSON when ``state`` is finished, else None."""
    job_id: str
    state: str
    metrics: Optional[dict]
    error: Optional[str]

    @property
    def finished(self) -> bool:
        return self.state == "finished"

    @classmethod
    def from_message(cls, m: dict) -> "JobResult":
        job_id, state = m.get("job_id"), m.get("state")
        metrics, error = m.get("metrics"), m.get("error")
        if not isinstance(job_id, str) or not isinstance(state, str):
            raise ProtocolError(f"result: expected string job_id and state, got {m!r:.200}")
        if metrics is not None and not isinstance(metrics, dict):
            raise ProtocolError(f"result.metrics: expected an object or null, got {type(metrics).__name__}")
        if state == "finished" and metrics is None:
            raise ProtocolError(f"result: job {job_id} is finished but has no metrics")
        return cls(job_id, state, metrics, error if isinstance(error, str) and error else None)


def read_scenario(scenario: Union[str, os.PathLike]) -> str:
    """Scenario YAML text from ``scenario``: a path (``os.PathLike``, or a
    string without a newline naming an existing file) is read; any other
    string is the YAML text itself. The server opens no file a client
    names, so a scenario whose ``controller.model`` names a file must be
    inlined first (``servobench submit`` does that; this client does not)."""
    if isinstance(scenario, os.PathLike) or ("\n" not in scenario and os.path.isfile(scenario)):
        with open(scenario, "r", encoding="utf-8") as f:
            return f.read()
    if not isinstance(scenario, str):
        raise TypeError(f"scenario: expected YAML text or a path, got {type(scenario).__name__}")
    if "\n" not in scenario and scenario.endswith((".yaml", ".yml")):
        raise FileNotFoundError(f"scenario file not found: {scenario}")
    return scenario


class Job:
    """A submitted (or attached) job. Its events are read from the client's
    connection on demand: iterate :meth:`progress` or call :meth:`result`."""

    def __init__(self, client: "Client", request_id: Any, job_id: str, kind: str,
                 on_progress: Optional[Callable[[Progress], None]] = None) -> None:
        self.client = client
        self.request_id = request_id
        self.job_id = job_id
        self.kind = kind
        self.on_progress = on_progress
        self.state = "queued"
        self.error: Optional[str] = None
        self.final: Optional[JobResult] = None
        self.last_progress: Optional[Progress] = None
        self.errors: List[ServobenchError] = []  # error replies about this job (e.g. to a command)
        self._events: Deque[dict] = collections.deque()

    def __repr__(self) -> str:
        return f"Job({self.job_id!r}, state={self.state!r})"

    @property
    def done(self) -> bool:
        return self.final is not None

    # -- events ------------------------------------------------------------

    def next_event(self, timeout: Optional[float] = None) -> dict:
        """The job's next raw event (a dict with ``type``), reading the
        connection as needed; ``result`` is the last one. Progress events
        also update :attr:`last_progress` and call ``on_progress``."""
        deadline = None if timeout is None else time.monotonic() + timeout
        while not self._events:
            if self.final is not None:
                raise ServobenchError("job_ended", f"job {self.job_id} already ended ({self.state})")
            remaining = None if deadline is None else max(0.0, deadline - time.monotonic())
            self.client._pump(remaining)
        event = self._events.popleft()
        self._note(event)
        return event

    def events(self, timeout: Optional[float] = None) -> Iterator[dict]:
        """Every raw event up to and including the ``result`` event (``timeout`` per event)."""
        while self.final is None:
            yield self.next_event(timeout)

    def progress(self, timeout: Optional[float] = None) -> Iterator[Progress]:
        """The progress events until the job ends; then :meth:`result` returns at once."""
        while self.final is None:
            event = self.next_event(timeout)
            if event["type"] == "progress":
                yield self.last_progress
            elif event["type"] in ("controller_start", "observe"):
                raise ServobenchError(
                    "controller_required",
                    f"job {self.job_id} has remote vehicles waiting for commands: drive it with "
                    "Client.drive(job, controller) or Client.fly()")

    def result(self, timeout: Optional[float] = None) -> dict:
        """Waits for the end of the job; its metrics when it finished. Raises
        :class:`JobFailed` (code = state) when it failed, was cancelled or
        interrupted. ``timeout`` bounds the wait for each event."""
        for _ in self.progress(timeout):
            pass
        assert self.final is not None
        if not self.final.finished:
            if self.errors and self.errors[-1].request_id == self.request_id:
                raise self.errors[-1]  # the job's own request failed after it was accepted
            raise JobFailed(self.job_id, self.final.state, self.final.error)
        return self.final.metrics

    def cancel(self) -> None:
        """Cancels the job (its result event, state cancelled, follows)."""
        self.client.cancel(self.job_id)

    # -- lockstep ----------------------------------------------------------

    def send_command(self, trial: int, tick: int, commands: List[List[float]]) -> None:
        """Answers an ``observe``: one command (4 finite numbers) per vehicle, in the observe's order."""
        rows = [finite_numbers(c, 4, f"commands[{i}]") for i, c in enumerate(commands)]
        self.client._send_command(self, trial, tick, rows)

    # -- internals ---------------------------------------------------------

    def _note(self, event: dict) -> None:
        t = event["type"]
        if t == "progress":
            try:
                p = Progress(self.job_id, int(event["done"]), int(event["total"]), str(event.get("unit", "")))
            except (KeyError, TypeError, ValueError):
                raise ProtocolError(f"progress: expected integer done and total, got {event!r:.200}") from None
            self.state = "running"
            self.last_progress = p
            if self.on_progress is not None:
                self.on_progress(p)
        elif t in ("controller_start", "observe"):
            self.state = "running"

    def _deliver(self, event: dict) -> None:
        t = event["type"]
        if t == "result":
            r = JobResult.from_message(event)
            self.final = r
            self.state = r.state
            self.error = r.error
        elif t == "error":
            err = ServobenchError.from_reply(event)
            self.errors.append(err)
            if event.get("id") == self.request_id:
                # An error with the submit's (or attach's) id after it was
                # accepted: no result event follows.
                self.final = JobResult(self.job_id, "failed", None, f"{err.message} ({err.code})")
                self.state = "failed"
                self.error = self.final.error
            # else: an error reply to one of our commands; the server ends
            # the job (controller_error) and its result event follows.
        self._events.append(event)


class Client:
    """One connection to a servobench server.

    ``Client(host, port, token=None)`` connects and sends ``hello`` (version
    1, the token when given). ``timeout`` bounds the wait for each reply to a
    request (None: forever); job events are waited for as long as the job
    runs unless a timeout is passed there.
    """

    def __init__(self, host: str = "127.0.0.1", port: int = DEFAULT_PORT, token: Optional[str] = None,
                 timeout: Optional[float] = 60.0, connect_timeout: Optional[float] = 30.0,
                 max_line_bytes: int = DEFAULT_MAX_LINE_BYTES, client_name: Optional[str] = None) -> None:
        self.host = host
        self.port = port
        self.timeout = timeout
        self._ids = itertools.count(1)
        self._jobs: Dict[str, List[Job]] = {}      # job_id -> its Jobs here (submitted, attached)
        self._job_requests: Dict[Any, Job] = {}    # submit/attach id -> Job
        self._command_ids: Dict[str, Job] = {}     # a job's command id -> Job
        self._conn = Connection.open(host, port, connect_timeout, max_line_bytes)
        hello: Dict[str, Any] = {"type": "hello", "id": self._next_id(), "version": PROTOCOL_VERSION,
                                 "client": client_name or f"servobench-python {__version__}"}
        if token is not None:
            hello["token"] = token
        try:
            reply = self._call(hello, "hello")
        except BaseException:
            self._conn.close()
            raise
        self.server = reply.get("server") if isinstance(reply.get("server"), str) else ""
        self.server_version = reply.get("version")

    # -- context manager ---------------------------------------------------

    def __enter__(self) -> "Client":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        """Closes the connection; the server cancels this connection's jobs that were not detached."""
        self._conn.close()

    @property
    def closed(self) -> bool:
        return self._conn.closed

    # -- requests ----------------------------------------------------------

    def submit(self, scenario: Union[str, os.PathLike], seed: Optional[int] = None, kind: str = "run",
               trials: Optional[int] = None, detach: bool = False, controller: Optional[str] = None,
               on_progress: Optional[Callable[[Progress], None]] = None) -> Job:
        """Submits a scenario (YAML text or a path, see :func:`read_scenario`)
        and returns its :class:`Job` once the server accepted it.

        ``kind`` is ``"run"`` or ``"montecarlo"`` (``trials`` only with the
        latter); ``seed`` overrides the scenario's; ``detach=True`` keeps the
        job running when this connection closes. ``controller`` is for
        scenarios with ``type: remote`` vehicles: ``"submitter"`` (the
        server's default: this connection drives them, see :meth:`drive`)
        or ``"attach"`` (another connection will :meth:`attach`); it is sent
        only when given. ``on_progress`` is called with each :class:`Progress`.
        """
        if kind not in ("run", "montecarlo"):
            raise ValueError(f"kind: expected 'run' or 'montecarlo', got {kind!r}")
        if trials is not None and kind != "montecarlo":
            raise ValueError("trials: only with kind 'montecarlo'")
        if controller is not None and controller not in ("submitter", "attach"):
            raise ValueError(f"controller: expected 'submitter' or 'attach', got {controller!r}")
        options: Dict[str, Any] = {}
        if seed is not None:
            options["seed"] = _integer(seed, "seed")
        if trials is not None:
            options["trials"] = _integer(trials, "trials")
        if detach:
            options["detach"] = True
        if controller is not None:
            options["controller"] = controller
        request = {"type": "submit", "id": self._next_id(), "scenario": read_scenario(scenario), "kind": kind,
                   "options": options}
        reply = self._call(request, "accepted")
        return self._register(Job(self, request["id"], _string(reply, "job_id", "accepted"), kind, on_progress))

    def attach(self, job_id: str, on_progress: Optional[Callable[[Progress], None]] = None) -> Job:
        """Takes over the remote vehicles of a job submitted with
        ``controller="attach"``; drive it with :meth:`drive`."""
        request = {"type": "attach", "id": self._next_id(), "job_id": job_id}
        reply = self._call(request, "attached")
        return self._register(Job(self, request["id"], _string(reply, "job_id", "attached"), "run", on_progress))

    def status(self, job_id: Optional[str] = None) -> List[dict]:
        """The job objects of this connection's jobs, or of the one ``job_id``."""
        request: Dict[str, Any] = {"type": "status", "id": self._next_id()}
        if job_id is not None:
            request["job_id"] = job_id
        return _jobs(self._call(request, "status"), "status")

    def cancel(self, job_id: str) -> None:
        """Stops a queued or running job (``unknown_job``, or ``bad_field`` when it already ended)."""
        self._call({"type": "cancel", "id": self._next_id(), "job_id": job_id}, "cancelled")

    def result(self, job_id: str) -> JobResult:
        """The stored result of any job (metrics None while it is queued or running)."""
        reply = self._call({"type": "result", "id": self._next_id(), "job_id": job_id}, "result")
        return JobResult.from_message(reply)

    def results(self, limit: int = 50) -> List[dict]:
        """The ``limit`` most recent stored jobs, newest first (the ``list`` request)."""
        return _jobs(self._call({"type": "list", "id": self._next_id(), "limit": _integer(limit, "limit")}, "list"),
                     "list")

    def compare(self, a: Union[str, dict], b: Union[str, dict]) -> dict:
        """Fetches two finished runs (job ids, or metrics dicts as they are)
        and compares them vehicle by vehicle and segment by segment, B - A:
        see :func:`servobench.compare.compare_metrics`."""
        from .compare import compare_metrics
        runs = []
        for which, x in (("a", a), ("b", b)):
            if isinstance(x, dict):
                runs.append((None, x))
                continue
            r = self.result(x)
            if not r.finished:
                raise JobFailed(x, r.state, r.error or f"compare: job {x} ({which}) is {r.state}, not finished")
            runs.append((x, r.metrics))
        return compare_metrics(runs[0][1], runs[1][1], a_job_id=runs[0][0], b_job_id=runs[1][0])

    # -- remote controllers ------------------------------------------------

    def drive(self, job: Job, controller, numpy: bool = False, timeout: Optional[float] = None) -> dict:
        """Drives the remote vehicles of ``job`` until it ends; its metrics.
        See :func:`servobench.controller.drive`."""
        from .controller import drive
        return drive(job, controller, numpy=numpy, timeout=timeout)

    def fly(self, scenario: Union[str, os.PathLike], controller, seed: Optional[int] = None, kind: str = "run",
            trials: Optional[int] = None, on_progress: Optional[Callable[[Progress], None]] = None,
            numpy: bool = False, timeout: Optional[float] = None) -> dict:
        """Submits ``scenario`` and flies its ``type: remote`` vehicles with
        ``controller`` (one instance per vehicle and trial: a
        RemoteController class, instance or factory, see
        :func:`servobench.controller.drive`); returns the metrics."""
        job = self.submit(scenario, seed=seed, kind=kind, trials=trials, on_progress=on_progress)
        return self.drive(job, controller, numpy=numpy, timeout=timeout)

    # -- internals ---------------------------------------------------------

    def _next_id(self) -> int:
        return next(self._ids)

    def _register(self, job: Job) -> Job:
        self._jobs.setdefault(job.job_id, []).append(job)
        self._job_requests[job.request_id] = job
        return job

    def _send_command(self, job: Job, trial: int, tick: int, commands: List[List[float]]) -> None:
        command_id = f"command/{job.job_id}"
        self._command_ids[command_id] = job
        self._conn.send({"type": "command", "id": command_id, "job_id": job.job_id, "trial": trial, "tick": tick,
                         "commands": commands})

    def _call(self, request: dict, expected: str) -> dict:
        """Sends a request and returns its reply (of type ``expected``);
        an error reply raises ServobenchError."""
        self._conn.send(request)
        deadline = None if self.timeout is None else time.monotonic() + self.timeout
        while True:
            remaining = None if deadline is None else max(0.0, deadline - time.monotonic())
            try:
                reply = self._pump(remaining, want_id=request["id"])
            except Timeout:
                raise Timeout(f"no reply to {request['type']} within {self.timeout:g} s") from None
            if reply is None:
                continue
            if reply["type"] == "error":
                raise ServobenchError.from_reply(reply)
            if reply["type"] != expected:
                raise ProtocolError(f"{request['type']}: expected a {expected!r} reply, got {reply['type']!r}")
            return reply

    def _pump(self, timeout: Optional[float], want_id: Any = None) -> Optional[dict]:
        """Reads one message: returns it when it answers ``want_id``, else
        routes it to its job (or drops what nobody waits for) and returns None."""
        m = self._conn.read(timeout)
        mid = m.get("id")
        t = m["type"]
        if want_id is not None and mid == want_id:
            return m
        # A job's events go to its Job by job_id, preferring the one whose
        # request (submit or attach) has the event's id; a job submitted and
        # attached on this same connection has two Jobs, and its result
        # reaches both. Errors go by id (submit, attach or command).
        targets: List[Job] = []
        jobs = self._jobs.get(m["job_id"], []) if t in _JOB_EVENTS and isinstance(m.get("job_id"), str) else []
        if t == "result":
            targets = list(jobs)
        elif jobs:
            targets = [next((j for j in jobs if j.request_id == mid), jobs[-1])]
        elif mid is not None:
            job = self._job_requests.get(mid) or (self._command_ids.get(mid) if isinstance(mid, str) else None)
            targets = [job] if job is not None else []
        if targets:
            for job in targets:
                if job.final is None:
                    job._deliver(m)
            return None
        if t == "error" and mid is None:
            # About a line whose id the server could not read; the closing
            # codes end the connection.
            err = ServobenchError.from_reply(m)
            if err.code in _CLOSING_CODES:
                self._conn.close()
            raise err
        return None  # unknown message types and ids: ignored (PROTOCOL.md, "Replies and events")


def _integer(v: Any, name: str) -> int:
    if isinstance(v, bool) or not isinstance(v, int):
        raise TypeError(f"{name}: expected an integer, got {v!r}")
    return v


def _string(reply: dict, key: str, what: str) -> str:
    v = reply.get(key)
    if not isinstance(v, str) or not v:
        raise ProtocolError(f"{what}: expected a non-empty string {key}, got {v!r}")
    return v


def _jobs(reply: dict, what: str) -> List[dict]:
    jobs = reply.get("jobs")
    if not isinstance(jobs, list) or not all(isinstance(j, dict) and isinstance(j.get("job_id"), str) for j in jobs):
        raise ProtocolError(f"{what}: expected jobs, an array of job objects, got {jobs!r:.200}")
    return jobs
