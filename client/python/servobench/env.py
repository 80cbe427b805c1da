"""One remote vehicle behind the Gymnasium method shapes, without Gymnasium.

:class:`ServobenchEnv` submits a scenario whose vehicle has
``controller: {type: remote, command: LEVEL}`` and drives it in lockstep:
``step(action)`` sends the action as the vehicle's command for the current
tick and waits for the server's next ``observe``. It has the methods and
attributes Gymnasium-based code calls (``reset(seed=None, options=None) ->
(obs, info)``, ``step(action) -> (obs, reward, terminated, truncated,
info)``, ``observation_space``, ``action_space``, ``close()``), so it plugs
into such code (``gymnasium.Env`` is not its base class; wrap it, or pass
it where a duck-typed env is accepted).

Episodes. ``reset()`` starts a job (kind ``run``) and returns the first
observation; the previous job, if still running, is cancelled. ``seed``:
the first ``reset(seed=s)`` runs with seed s, later ``reset()`` calls with
s + 1, s + 2, ... (Gymnasium's "seed once" convention); without any seed
every episode uses the scenario's seed (and, without noise in the scenario,
is the same episode).

Observation: a flat vector of ``4 N + 9`` floats for N target points: per
point ``x - x*, y - y*`` (normalised image coordinates, current minus
desired), ``Z`` (m), ``valid`` (1 or 0; an invalid point is all zeros),
then ``v_W_mps`` (3), ``rpy_rad`` (3), ``omega_B_radps`` (3). ``info``
carries the full :class:`~servobench.messages.Observation` (``info["obs"]``)
and the :class:`~servobench.messages.Setup` is ``env.setup``.

Action: the 4 numbers of the vehicle's command level (``action_space``
says which; e.g. wrench ``[tau_x, tau_y, tau_z (N m), thrust (N)]``).

Reward, per step: ``-e_rms`` with ``e_rms`` the RMS feature error in pixels
of the observation the step returns,

    e_rms = sqrt( (1/n) sum_{valid i} (fx (x_i - x*_i))^2 + (fy (y_i - y*_i))^2 )

(normalised coordinates times the believed focal lengths; n valid points).
With no valid point the step gets ``-lost_penalty_px`` (default: the image
diagonal in pixels, the largest error a visible point can have).

End of an episode: when the job's result arrives. If the vehicle ended
``crashed``, ``diverged``, ``numerical_error`` or with a controller fault
(``controller_error``, ``controller_timeout``, ``controller_disconnected``),
or the job did not finish, the step returns ``terminated=True`` and reward
``-crash_penalty`` (default 1000); when the mission simply ran out it
returns ``truncated=True`` (a time limit) and reward 0. Either way ``obs``
repeats the last observation and ``info["metrics"]`` holds the run's
metrics (``info["status"]`` the vehicle's status).
"""

from __future__ import annotations

import math
import os
import random
from typing import Any, List, Optional, Sequence, Tuple, Union

from .client import Client, Job, JobResult, read_scenario
from .errors import ProtocolError, ServobenchError, Timeout
from .messages import (COMMAND_FIELDS, Observation, Setup, feature_rms_px, parse_controller_start,
                       parse_observe)
from ._wire import finite_numbers

FAILURE_STATUSES = ("crashed", "diverged", "numerical_error", "controller_error", "controller_timeout",
                    "controller_disconnected")

_INF = math.inf


class Box:
    """A box of ``shape`` floats between ``low`` and ``high`` (the shape of
    ``gymnasium.spaces.Box``, as plain lists). ``names`` label the entries."""

    def __init__(self, low: Sequence[float], high: Sequence[float], names: Optional[Sequence[str]] = None,
                 dtype: str = "float64") -> None:
        if len(low) != len(high):
            raise ValueError("Box: low and high differ in length")
        self.low = [float(x) for x in low]
        self.high = [float(x) for x in high]
        self.shape = (len(self.low),)
        self.dtype = dtype
        self.names = list(names) if names is not None else None

    def contains(self, x: Any) -> bool:
        try:
            values = [float(v) for v in x]
        except (TypeError, ValueError):
            return False
        return len(values) == self.shape[0] and all(lo <= v <= hi for lo, v, hi in zip(self.low, values, self.high))

    def sample(self, rng: Optional[random.Random] = None) -> List[float]:
        """Uniform in finite bounds, a unit normal (shifted into half-bounded ones) elsewhere."""
        rng = rng or random
        out = []
        for lo, hi in zip(self.low, self.high):
            if math.isfinite(lo) and math.isfinite(hi):
                out.append(rng.uniform(lo, hi))
            elif math.isfinite(lo):
                out.append(lo + abs(rng.gauss(0.0, 1.0)))
            elif math.isfinite(hi):
                out.append(hi - abs(rng.gauss(0.0, 1.0)))
            else:
                out.append(rng.gauss(0.0, 1.0))
        return out

    def to_dict(self) -> dict:
        return {"type": "Box", "shape": list(self.shape), "dtype": self.dtype, "low": self.low, "high": self.high,
                "names": self.names}

    def __repr__(self) -> str:
        return f"Box(shape={self.shape}, names={self.names})"


def action_box(setup: Setup) -> Box:
    """The command level's 4 numbers; thrusts are >= 0, tilts within +-pi/2."""
    level = setup.command
    half_pi = math.pi / 2
    low, high = {
        "wrench": ([-_INF, -_INF, -_INF, 0.0], [_INF, _INF, _INF, _INF]),
        "rotor_thrusts": ([0.0] * 4, [_INF] * 4),
        "attitude_thrust": ([-half_pi, -half_pi, -_INF, 0.0], [half_pi, half_pi, _INF, _INF]),
        "velocity": ([-_INF] * 4, [_INF] * 4),
    }[level]
    return Box(low, high, names=list(COMMAND_FIELDS[level]))


def observation_box(setup: Setup) -> Box:
    names: List[str] = []
    low: List[float] = []
    high: List[float] = []
    for i in range(setup.num_points):
        names += [f"ex_{i}", f"ey_{i}", f"depth_m_{i}", f"valid_{i}"]
        low += [-_INF, -_INF, 0.0, 0.0]
        high += [_INF, _INF, _INF, 1.0]
    for group in ("v_W_mps", "rpy_rad", "omega_B_radps"):
        names += [f"{group}[{k}]" for k in range(3)]
        low += [-_INF] * 3
        high += [_INF] * 3
    return Box(low, high, names=names)


class ServobenchEnv:
    """See the module docstring. ``scenario``: YAML text or a path, with
    exactly one ``type: remote`` vehicle. Either pass a connected
    ``client`` (kept open by :meth:`close`) or ``host``/``port``/``token``
    (the env opens and closes its own). ``event_timeout`` bounds each wait
    for the server (None: forever). ``numpy=True`` returns numpy arrays."""

    metadata = {"render_modes": []}
    render_mode = None

    def __init__(self, scenario: Union[str, os.PathLike], client: Optional[Client] = None,
                 host: str = "127.0.0.1", port: int = 7878, token: Optional[str] = None,
                 crash_penalty: float = 1000.0, lost_penalty_px: Optional[float] = None,
                 numpy: bool = False, event_timeout: Optional[float] = None) -> None:
        self.scenario_text = read_scenario(scenario)
        self.client = client if client is not None else Client(host, port, token)
        self._own_client = client is None
        self.crash_penalty = float(crash_penalty)
        self.lost_penalty_px = lost_penalty_px
        self.numpy = numpy
        self.event_timeout = event_timeout
        self.job: Optional[Job] = None
        self.setup: Optional[Setup] = None
        self.metrics: Optional[dict] = None       # of the last finished episode
        self._job_seed: Optional[int] = None
        self._fresh = False                        # started, first observe not read yet
        self._next_seed: Optional[int] = None
        self._last: Optional[Observation] = None
        self._over = True
        self._spaces: Optional[Tuple[Box, Box]] = None
        if self.numpy:
            from .messages import _numpy
            self._np = _numpy()

    # -- spaces ------------------------------------------------------------

    @property
    def observation_space(self) -> Box:
        return self._ensure_spaces()[0]

    @property
    def action_space(self) -> Box:
        return self._ensure_spaces()[1]

    def _ensure_spaces(self) -> Tuple[Box, Box]:
        # Known from the controller_start: before the first reset, the
        # episode is started here and reused by reset().
        if self._spaces is None:
            self._start(None)
        return self._spaces

    # -- the Gymnasium methods ---------------------------------------------

    def reset(self, seed: Optional[int] = None, options: Optional[dict] = None):
        if seed is not None:
            self._next_seed = int(seed)
        use = self._next_seed
        if self._next_seed is not None:
            self._next_seed += 1
        if not (self._fresh and use == self._job_seed):
            self._start(use)
        self._fresh = False
        event = self._next_lockstep()
        if event["type"] != "observe":
            raise ServobenchError("episode_empty", f"job {self.job.job_id} ended before its first observation "
                                  f"({self.job.state}{': ' + self.job.error if self.job.error else ''})")
        obs = self._observation(event)
        self._over = False
        return self._vector(obs), self._info(obs)

    def step(self, action):
        if self._over or self.job is None or self._last is None:
            raise RuntimeError("ServobenchEnv.step: call reset() first (the episode is over or not started)")
        command = finite_numbers(action, 4, "action")
        self.job.send_command(self._last.trial, self._last.tick, [command])
        event = self._next_lockstep()
        if event["type"] == "observe":
            obs = self._observation(event)
            return self._vector(obs), self._reward(obs), False, False, self._info(obs)
        # The job ended: its result.
        self._over = True
        final = self.job.final
        self.metrics = final.metrics
        status = _vehicle_status(final, self.setup)
        failed = not final.finished or status in FAILURE_STATUSES
        info = self._info(self._last)
        info.update({"metrics": final.metrics, "status": status, "state": final.state, "error": final.error})
        return self._vector(self._last), -self.crash_penalty if failed else 0.0, failed, not failed, info

    def close(self) -> None:
        try:
            self._end_job()
        finally:
            if self._own_client:
                self.client.close()

    def render(self):  # Gymnasium's signature; there is nothing to render
        return None

    def __enter__(self) -> "ServobenchEnv":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # -- internals ---------------------------------------------------------

    def _start(self, seed: Optional[int]) -> None:
        self._end_job()
        self.job = self.client.submit(self.scenario_text, seed=seed)
        self._job_seed = seed
        self._last = None
        while True:
            event = self.job.next_event(self.event_timeout)
            if event["type"] == "controller_start":
                break
            if event["type"] == "error" and self.job.errors:
                raise self.job.errors[-1]
            if event["type"] == "result":
                raise ServobenchError("episode_empty", f"job {self.job.job_id} ended before controller_start "
                                      "(does the scenario have a type: remote vehicle?)")
        start = parse_controller_start(event, self.numpy)
        if len(start.vehicles) != 1:
            self._end_job()
            raise ValueError(f"ServobenchEnv drives exactly one remote vehicle; the scenario has "
                             f"{len(start.vehicles)}")
        self.setup = start.vehicles[0]
        self._spaces = (observation_box(self.setup), action_box(self.setup))
        self._fresh = True

    def _end_job(self) -> None:
        job, self.job = self.job, None
        self._fresh = False
        self._over = True
        if job is None or job.done or self.client.closed:
            return
        try:
            self.client.cancel(job.job_id)
            for _ in job.events(timeout=30.0):
                pass
        except Timeout:
            job.final = JobResult(job.job_id, "cancelled", None, "abandoned by ServobenchEnv")  # drop late events
        except ServobenchError:
            pass  # it ended meanwhile

    def _next_lockstep(self) -> dict:
        while True:
            event = self.job.next_event(self.event_timeout)
            t = event["type"]
            if t in ("observe", "result"):
                return event
            if t == "error":
                raise self.job.errors[-1]
            if t == "controller_start":
                raise ProtocolError("controller_start in the middle of an episode (a kind run job has one)")

    def _observation(self, event: dict) -> Observation:
        obs = parse_observe(event, self.numpy)
        if len(obs.vehicles) != 1 or obs.vehicles[0].index != self.setup.index:
            raise ProtocolError(f"observe: expected vehicle {self.setup.index} alone, got "
                                f"{[v.index for v in obs.vehicles]}")
        self._last = obs.vehicles[0]
        return self._last

    def _reward(self, obs: Observation) -> float:
        rms = feature_rms_px(obs, self.setup.intrinsics)
        if rms is None:
            if self.lost_penalty_px is not None:
                return -float(self.lost_penalty_px)
            return -math.hypot(self.setup.intrinsics.width_px, self.setup.intrinsics.height_px)
        return -rms

    def _vector(self, obs: Observation):
        out: List[float] = []
        for f, g in zip(obs.features, obs.desired):
            if f.valid:
                out += [float(f.normalized[0]) - float(g.normalized[0]), float(f.normalized[1]) - float(g.normalized[1]),
                        float(f.depth_m), 1.0]
            else:
                out += [0.0, 0.0, 0.0, 0.0]
        for _ in range(self.setup.num_points - len(obs.features)):
            out += [0.0, 0.0, 0.0, 0.0]
        for vec in (obs.v_W_mps, obs.rpy_rad, obs.omega_B_radps):
            out += [float(x) for x in vec]
        return self._np.array(out, dtype=float) if self.numpy else out

    def _info(self, obs: Observation) -> dict:
        return {"obs": obs, "tick": obs.tick, "time_s": obs.time_s, "segment": obs.segment,
                "feature_rms_px": feature_rms_px(obs, self.setup.intrinsics), "job_id": self.job.job_id}


def _vehicle_status(final: JobResult, setup: Optional[Setup]) -> Optional[str]:
    if final.metrics is None or setup is None:
        return None
    vehicles = final.metrics.get("vehicles")
    if not isinstance(vehicles, list):
        return None
    for v in vehicles:
        if isinstance(v, dict) and v.get("name") == setup.name:
            return v.get("status")
    if 0 <= setup.index < len(vehicles) and isinstance(vehicles[setup.index], dict):
        return vehicles[setup.index].get("status")
    return None
