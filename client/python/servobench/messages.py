"""The lockstep messages as Python objects (server/PROTOCOL.md).

``controller_start`` gives one :class:`Setup` per remote vehicle,
``observe`` one :class:`Observation` per remote vehicle still flying. Vectors
are lists of floats, or ``numpy.ndarray`` (float64) when parsed with
``numpy=True`` (numpy is imported only then). Frames: W world (z up), B body
(x forward, y left, z up), C camera (OpenCV: x right, y down, z optical
axis); SI units, angles in rad, quaternions ``[w, x, y, z]``.

The server writes a non-finite number as ``null`` (JSON has no NaN or Inf,
e.g. the pixels of a feature out of view): it is read as ``nan``. Every
other number arrives bit-exact (shortest round-trip text both ways).

Malformed messages raise :class:`~servobench.errors.ProtocolError` naming the
field, e.g. ``observe.vehicles[0].p_W_m: expected 3 numbers, got 2``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, List, Optional

from .errors import ProtocolError

COMMAND_LEVELS = ("wrench", "rotor_thrusts", "attitude_thrust", "velocity")

# What the 4 numbers of a command mean, per level (controller.h).
COMMAND_FIELDS = {
    "wrench": ("tau_x_nm", "tau_y_nm", "tau_z_nm", "thrust_n"),
    "rotor_thrusts": ("f1_n", "f2_n", "f3_n", "f4_n"),
    "attitude_thrust": ("roll_rad", "pitch_rad", "yaw_rate_radps", "thrust_n"),
    "velocity": ("vx_mps", "vy_mps", "vz_mps", "yaw_rate_radps"),
}


def _numpy():
    try:
        import numpy
    except ImportError as e:  # pragma: no cover - depends on the machine
        raise ImportError("numpy=True needs numpy (Debian: python3-numpy); the default (lists) does not") from e
    return numpy


class _Reader:
    """Typed access to one JSON object, errors naming the path."""

    def __init__(self, obj: Any, path: str, as_numpy: bool) -> None:
        if not isinstance(obj, dict):
            raise ProtocolError(f"{path}: expected an object, got {_kind(obj)}")
        self.obj = obj
        self.path = path
        self.np = _numpy() if as_numpy else None

    def sub(self, key: str) -> "_Reader":
        return _Reader(self.get(key), f"{self.path}.{key}", self.np is not None)

    def get(self, key: str) -> Any:
        if key not in self.obj:
            raise ProtocolError(f"{self.path}.{key}: missing required field")
        return self.obj[key]

    def number(self, key: str) -> float:
        return _number(self.get(key), f"{self.path}.{key}")

    def integer(self, key: str) -> int:
        v = self.get(key)
        if isinstance(v, bool) or not isinstance(v, int):
            raise ProtocolError(f"{self.path}.{key}: expected an integer, got {_kind(v)}")
        return v

    def boolean(self, key: str) -> bool:
        v = self.get(key)
        if not isinstance(v, bool):
            raise ProtocolError(f"{self.path}.{key}: expected a boolean, got {_kind(v)}")
        return v

    def string(self, key: str) -> str:
        v = self.get(key)
        if not isinstance(v, str):
            raise ProtocolError(f"{self.path}.{key}: expected a string, got {_kind(v)}")
        return v

    def vector(self, key: str, n: int):
        return self.wrap(_vector(self.get(key), n, f"{self.path}.{key}"))

    def wrap(self, values: list):
        return self.np.array(values, dtype=float) if self.np is not None else values

    def array(self, key: str) -> list:
        v = self.get(key)
        if not isinstance(v, list):
            raise ProtocolError(f"{self.path}.{key}: expected an array, got {_kind(v)}")
        return v


def _kind(v: Any) -> str:
    if v is None:
        return "null"
    if isinstance(v, bool):
        return "a boolean"
    if isinstance(v, (int, float)):
        return f"the number {v!r}"
    if isinstance(v, str):
        return f"the string {v[:40]!r}"
    if isinstance(v, list):
        return f"an array of {len(v)}"
    return "an object"


def _number(v: Any, path: str) -> float:
    if v is None:
        return math.nan  # a non-finite value, sent as null
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ProtocolError(f"{path}: expected a number, got {_kind(v)}")
    return float(v)


def _vector(v: Any, n: int, path: str) -> List[float]:
    if not isinstance(v, list) or len(v) != n:
        raise ProtocolError(f"{path}: expected {n} numbers, got {_kind(v)}")
    return [_number(x, f"{path}[{i}]") for i, x in enumerate(v)]


@dataclass
class Intrinsics:
    """Pinhole intrinsics as the controller believes them."""
    fx_px: float
    fy_px: float
    cx_px: float
    cy_px: float
    width_px: int
    height_px: int


@dataclass
class Goal:
    """One point's goal: s* (normalised image coordinates) and its depth Z*."""
    normalized: Any  # [x*, y*]
    depth_m: float


@dataclass
class Feature:
    """One point as the camera delivered it in its last frame."""
    pixel_px: Any      # [u, v]
    normalized: Any    # [x, y] with the believed intrinsics
    depth_m: float
    valid: bool        # detected (inside the image, in front of the camera)


@dataclass
class Setup:
    """What a controller learns once per episode (``controller_start``)."""
    index: int                 # the vehicle's index in the scenario
    name: str
    command: str               # the command level the scenario declares
    trial: int                 # Monte Carlo trial (0 for a run)
    mass_kg: float
    inertia_kgm2: Any          # [Jxx, Jyy, Jzz]
    gravity_mps2: float
    R_BC: Any                  # camera-to-body rotation, rows
    p_BC_m: Any                # camera position in B
    intrinsics: Intrinsics
    control_period_s: float
    num_points: int
    goal: List[Goal]           # s*, Z* of the first mission segment
    goal_yaw_rad: float
    raw: dict = field(repr=False, default_factory=dict)  # the vehicle's JSON as received
    variant: Optional[int] = None  # Monte Carlo variant (None for a run)


@dataclass
class Observation:
    """What a controller sees at one control tick (``observe``)."""
    index: int
    trial: int
    tick: int
    time_s: float
    features: List[Feature]
    desired: List[Goal]
    segment: int
    goal_changed: bool
    goal_yaw_rad: float
    p_W_m: Any
    v_W_mps: Any
    q_WB: Any                  # [w, x, y, z]
    rpy_rad: Any               # ZYX Euler angles of q_WB
    omega_B_radps: Any
    specific_force_B_mps2: Any
    last_command: Any          # the command applied at the previous tick (after clipping)
    raw: dict = field(repr=False, default_factory=dict)


def _goal(r: _Reader) -> Goal:
    return Goal(normalized=r.vector("normalized", 2), depth_m=r.number("depth_m"))


def _goals(r: _Reader, key: str) -> List[Goal]:
    return [_goal(_Reader(g, f"{r.path}.{key}[{i}]", r.np is not None)) for i, g in enumerate(r.array(key))]


def parse_setup(vehicle: Any, trial: int, path: str, as_numpy: bool = False,
                variant: Optional[int] = None) -> Setup:
    """One element of ``controller_start.vehicles``."""
    v = _Reader(vehicle, path, as_numpy)
    command = v.string("command")
    if command not in COMMAND_LEVELS:
        raise ProtocolError(f"{path}.command: unknown level {command!r}; known: {', '.join(COMMAND_LEVELS)}")
    s = v.sub("setup")
    i = s.sub("intrinsics")
    R = _Reader(s.obj, s.path, False).array("R_BC")
    if len(R) != 3:
        raise ProtocolError(f"{s.path}.R_BC: expected 3 rows, got {_kind(R)}")
    rows = [_vector(row, 3, f"{s.path}.R_BC[{k}]") for k, row in enumerate(R)]
    name = vehicle.get("name")
    return Setup(
        index=v.integer("index"),
        name=name if isinstance(name, str) else "",
        command=command,
        trial=trial,
        mass_kg=s.number("mass_kg"),
        inertia_kgm2=s.vector("inertia_kgm2", 3),
        gravity_mps2=s.number("gravity_mps2"),
        R_BC=s.np.array(rows, dtype=float) if s.np is not None else rows,
        p_BC_m=s.vector("p_BC_m", 3),
        intrinsics=Intrinsics(fx_px=i.number("fx_px"), fy_px=i.number("fy_px"), cx_px=i.number("cx_px"),
                              cy_px=i.number("cy_px"), width_px=i.integer("width_px"),
                              height_px=i.integer("height_px")),
        control_period_s=s.number("control_period_s"),
        num_points=s.integer("num_points"),
        goal=_goals(s, "goal"),
        goal_yaw_rad=s.number("goal_yaw_rad"),
        raw=vehicle,
        variant=variant,
    )


def parse_observation(vehicle: Any, trial: int, tick: int, time_s: float, path: str,
                      as_numpy: bool = False) -> Observation:
    """One element of ``observe.vehicles`` (``trial``, ``tick``, ``time_s`` from the event)."""
    v = _Reader(vehicle, path, as_numpy)
    features = []
    for k, f in enumerate(v.array("features")):
        fr = _Reader(f, f"{path}.features[{k}]", as_numpy)
        features.append(Feature(pixel_px=fr.vector("pixel_px", 2), normalized=fr.vector("normalized", 2),
                                depth_m=fr.number("depth_m"), valid=fr.boolean("valid")))
    return Observation(
        index=v.integer("index"), trial=trial, tick=tick, time_s=time_s,
        features=features, desired=_goals(v, "desired"),
        segment=v.integer("segment"), goal_changed=v.boolean("goal_changed"),
        goal_yaw_rad=v.number("goal_yaw_rad"),
        p_W_m=v.vector("p_W_m", 3), v_W_mps=v.vector("v_W_mps", 3), q_WB=v.vector("q_WB", 4),
        rpy_rad=v.vector("rpy_rad", 3), omega_B_radps=v.vector("omega_B_radps", 3),
        specific_force_B_mps2=v.vector("specific_force_B_mps2", 3), last_command=v.vector("last_command", 4),
        raw=vehicle,
    )


@dataclass
class ControllerStart:
    job_id: str
    trial: int
    vehicles: List[Setup]
    variant: Optional[int] = None


@dataclass
class Observe:
    job_id: str
    trial: int
    tick: int
    time_s: float
    vehicles: List[Observation]


def parse_controller_start(event: dict, as_numpy: bool = False) -> ControllerStart:
    r = _Reader(event, "controller_start", False)
    trial = r.integer("trial")
    variant = r.integer("variant") if event.get("variant") is not None else None
    vehicles = [parse_setup(v, trial, f"controller_start.vehicles[{k}]", as_numpy, variant)
                for k, v in enumerate(r.array("vehicles"))]
    return ControllerStart(job_id=r.string("job_id"), trial=trial, vehicles=vehicles, variant=variant)


def parse_observe(event: dict, as_numpy: bool = False) -> Observe:
    r = _Reader(event, "observe", False)
    trial, tick, time_s = r.integer("trial"), r.integer("tick"), r.number("time_s")
    vehicles = [parse_observation(v, trial, tick, time_s, f"observe.vehicles[{k}]", as_numpy)
                for k, v in enumerate(r.array("vehicles"))]
    return Observe(job_id=r.string("job_id"), trial=trial, tick=tick, time_s=time_s, vehicles=vehicles)


def feature_rms_px(obs: Observation, intrinsics: Intrinsics) -> Optional[float]:
    """RMS over the valid points of the pixel distance to s*:
    sqrt(mean_i (fx (x_i - x*_i))^2 + (fy (y_i - y*_i))^2), from the
    normalised coordinates; None when no point is valid."""
    total = 0.0
    n = 0
    for f, g in zip(obs.features, obs.desired):
        if not f.valid:
            continue
        ex = intrinsics.fx_px * (float(f.normalized[0]) - float(g.normalized[0]))
        ey = intrinsics.fy_px * (float(f.normalized[1]) - float(g.normalized[1]))
        total += ex * ex + ey * ey
        n += 1
    return math.sqrt(total / n) if n else None
