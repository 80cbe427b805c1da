"""An in-process fake servobench server for the client's unit tests.

A thread listens on loopback, accepts one connection and runs a *script*
(a function of a :class:`Peer`) that speaks the protocol line by line: it
reads what the client sent (``expect``) and writes replies and events
(``send``, or raw bytes with ``send_raw``). Assertions in the script fail
the test: :meth:`FakeServer.check` re-raises them in the test's thread.
"""

from __future__ import annotations

import json
import math
import socket
import threading
from typing import Callable, List, Optional


class Peer:
    def __init__(self, conn: socket.socket) -> None:
        self.conn = conn
        self.buffer = b""
        self.received: List[dict] = []
        conn.settimeout(10.0)

    def recv(self) -> Optional[dict]:
        """The client's next line as JSON; None when the client closed."""
        while b"\n" not in self.buffer:
            try:
                chunk = self.conn.recv(65536)
            except (ConnectionResetError, socket.timeout):
                return None
            if not chunk:
                return None
            self.buffer += chunk
        line, self.buffer = self.buffer.split(b"\n", 1)
        msg = json.loads(line.decode("utf-8"))
        self.received.append(msg)
        return msg

    def expect(self, type_: str, **fields) -> dict:
        msg = self.recv()
        assert msg is not None, f"expected a {type_!r} request, the client closed the connection"
        assert msg.get("type") == type_, f"expected a {type_!r} request, got {msg!r}"
        for k, v in fields.items():
            assert msg.get(k) == v, f"{type_}.{k}: expected {v!r}, got {msg.get(k)!r}"
        return msg

    def send(self, msg: dict) -> None:
        self.send_raw(json.dumps(msg, separators=(",", ":")).encode() + b"\n")

    def send_raw(self, data: bytes) -> None:
        self.conn.sendall(data)

    def reply(self, request: dict, type_: str, **fields) -> None:
        self.send({"type": type_, "id": request["id"], **fields})

    def error(self, request: Optional[dict], code: str, message: str) -> None:
        self.send({"type": "error", "id": None if request is None else request["id"], "code": code,
                   "message": message})

    def close(self) -> None:
        try:
            self.conn.shutdown(socket.SHUT_RDWR)
        except OSError:
            pass
        self.conn.close()

    def wait_closed(self) -> None:
        """Reads until the client closes (what it sent meanwhile is in ``received``)."""
        while self.recv() is not None:
            pass


class FakeServer:
    """``with FakeServer(script) as server: Client("127.0.0.1", server.port)``.

    ``hello=True`` answers the client's hello before the script runs."""

    def __init__(self, script: Callable[[Peer], None], hello: bool = True) -> None:
        self.script = script
        self.hello = hello
        self.listener = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self.listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self.listener.bind(("127.0.0.1", 0))
        self.listener.listen(1)
        self.listener.settimeout(10.0)
        self.port = self.listener.getsockname()[1]
        self.peer: Optional[Peer] = None
        self.failure: Optional[BaseException] = None
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self) -> None:
        try:
            conn, _ = self.listener.accept()
            self.peer = Peer(conn)
            if self.hello:
                h = self.peer.expect("hello", version=1)
                self.peer.reply(h, "hello", version=1, server="fake 0")
            self.script(self.peer)
        except BaseException as e:  # reported by check()
            self.failure = e
        finally:
            if self.peer is not None:
                self.peer.close()
            self.listener.close()

    def check(self, timeout: float = 10.0) -> None:
        self.thread.join(timeout)
        assert not self.thread.is_alive(), "the fake server's script did not finish"
        if self.failure is not None:
            raise AssertionError(f"fake server script failed: {self.failure!r}") from self.failure

    @property
    def received(self) -> List[dict]:
        return self.peer.received if self.peer is not None else []

    def __enter__(self) -> "FakeServer":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self.thread.join(10.0)
        if exc_type is None:
            self.check(0.1)


# ---- protocol messages the scripts send -----------------------------------

def metrics(scenario: str = "fake", vehicles=None) -> dict:
    """A run's metrics in the shape of servobench run --json."""
    if vehicles is None:
        vehicles = [vehicle_metrics("uav0")]
    return {"scenario": scenario, "seed": 1, "sim_time_s": 1.0, "wall_time_s": 0.1, "realtime_factor": 10.0,
            "threads": 1, "vehicles": vehicles}


def vehicle_metrics(name: str, status: str = "converged", segments=None, tilt: float = 3.0,
                    p50: Optional[float] = 10.0) -> dict:
    if segments is None:
        segments = [segment_metrics("hold")]
    return {"name": name, "controller": "remote", "kind": "quadrotor", "status": status, "reason": "",
            "features_lost_steps": 0, "max_tilt_deg": tilt,
            "solver": {"count": 0 if p50 is None else 100, "infeasible": 0, "fallbacks": 0,
                       "iterations_mean": None if p50 is None else 3.0,
                       "solve_us": None if p50 is None else {"min": 1.0, "p50": p50, "mean": p50, "p99": 2 * p50,
                                                              "max": 3 * p50}},
            "segments": segments}


def segment_metrics(name: str, status: str = "converged", settle: Optional[float] = 1.5,
                    steady: float = 0.3) -> dict:
    return {"name": name, "status": status, "reason": "", "duration_s": 5.0, "settle_time_s": settle,
            "steady_state_px": steady, "feature_rms_px": 4.0, "initial_feature_rms_px": 10.0,
            "final_feature_rms_px": 0.2, "overshoot_m": 0.01, "max_tilt_deg": 2.0, "min_altitude_m": 1.4,
            "max_speed_mps": 0.2, "constraint_violations": 0, "features_lost_steps": 0, "mixer_saturated_steps": 0}


def setup_vehicle(index: int = 0, name: str = "vehicle0", command: str = "wrench", mass: float = 1.5,
                  num_points: int = 4) -> dict:
    return {"index": index, "name": name, "command": command, "setup": {
        "mass_kg": mass, "inertia_kgm2": [0.034, 0.046, 0.098], "gravity_mps2": 9.81,
        "R_BC": [[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]], "p_BC_m": [0.0, 0.0, 0.0],
        "intrinsics": {"fx_px": 700.0, "fy_px": 700.0, "cx_px": 640.0, "cy_px": 360.0, "width_px": 1280,
                       "height_px": 720},
        "control_period_s": 0.01, "num_points": num_points,
        "goal": [{"normalized": [0.1 * (i % 2) - 0.05, 0.1 * (i // 2) - 0.05], "depth_m": 1.3}
                 for i in range(num_points)],
        "goal_yaw_rad": 0.0}}


def controller_start(request_id, job_id: str, vehicles, trial: int = 0) -> dict:
    return {"type": "controller_start", "id": request_id, "job_id": job_id, "trial": trial, "vehicles": vehicles}


def observe_vehicle(index: int = 0, tick: int = 0, num_points: int = 4, offset: float = 0.01,
                    valid=None, z: float = 1.5) -> dict:
    """A vehicle's observation: features at the goal of setup_vehicle plus ``offset`` (grows with the tick)."""
    features = []
    desired = []
    for i in range(num_points):
        gx, gy = 0.1 * (i % 2) - 0.05, 0.1 * (i // 2) - 0.05
        x, y = gx + offset * (1 + tick), gy - 0.5 * offset
        features.append({"pixel_px": [640 + 700 * x, 360 + 700 * y], "normalized": [x, y], "depth_m": z,
                         "valid": True if valid is None else bool(valid[i])})
        desired.append({"normalized": [gx, gy], "depth_m": 1.3})
    yaw = 0.01 * tick
    return {"index": index, "features": features, "desired": desired, "segment": 0, "goal_changed": tick == 0,
            "goal_yaw_rad": 0.0, "p_W_m": [0.0, 0.1 * index, 1.5], "v_W_mps": [0.01 * tick, 0.0, -0.02],
            "q_WB": [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)], "rpy_rad": [0.0, 0.0, yaw],
            "omega_B_radps": [0.0, 0.0, 0.01], "specific_force_B_mps2": [0.0, 0.0, 9.81],
            "last_command": [0.0, 0.0, 0.0, 14.715 if tick else 0.0]}


def observe(request_id, job_id: str, tick: int, vehicles, trial: int = 0, period: float = 0.01) -> dict:
    return {"type": "observe", "id": request_id, "job_id": job_id, "trial": trial, "tick": tick,
            "time_s": tick * period, "vehicles": vehicles}
