"""Remote controllers: a Python controller flying a server's vehicles in lockstep.

A scenario vehicle with ``controller: {type: remote, command: LEVEL}`` is
driven by a client. Per episode (a run, or each Monte Carlo trial) the
server sends ``controller_start`` with every remote vehicle's
:class:`~servobench.messages.Setup`; then, per control tick, ``observe`` with
an :class:`~servobench.messages.Observation` of each remote vehicle still
flying, and waits for one ``command`` (4 numbers per vehicle) before it
simulates the tick. A controller's speed therefore never changes a run.

Subclass :class:`RemoteController`::

    class Hover(servobench.RemoteController):
        command = "wrench"                      # the level it outputs
        def reset(self, setup):
            self.weight = setup.mass_kg * setup.gravity_mps2
        def step(self, obs):
            return [0.0, 0.0, 0.0, self.weight]

    metrics = client.fly("hover.yaml", Hover)

Command levels (the 4 numbers): ``wrench`` [tau_x, tau_y, tau_z (N m, body
B), thrust (N)]; ``rotor_thrusts`` [f1..f4] (N, the mixer's rotor order);
``attitude_thrust`` [roll, pitch (rad, ZYX), yaw_rate (rad/s), thrust (N)];
``velocity`` [v_x, v_y, v_z (m/s, world W), yaw_rate (rad/s)].

**One controller per vehicle and episode.** :func:`drive` (and
``Client.fly``) creates a fresh controller for every remote vehicle of every
episode from what it is given:

* a ``RemoteController`` subclass: called with no arguments;
* a ``RemoteController`` instance: deep-copied (``copy.deepcopy``), the
  instance itself is never reset or stepped, so it can be passed as a
  configured prototype;
* any other callable: a factory, called as ``factory(setup)`` with the
  vehicle's :class:`~servobench.messages.Setup` (its ``index``, ``name``,
  ``command``, ``trial``, ...), returning a RemoteController (or any object
  with ``command``, ``reset`` and ``step``).

Then ``reset(setup)`` is called once before its first ``step``. A Monte
Carlo job has one episode per (trial, variant); the server runs them one
after another, each opened by its own ``controller_start`` (fresh
controllers), and every ``observe`` goes to the controllers of its trial.
The controllers of the 64 most recently started episodes are kept (older
ones are dropped, so a long study does not accumulate them).
"""

from __future__ import annotations

import collections
import copy
from typing import Any, Callable, Dict, Optional, Sequence, Union

from .errors import ProtocolError, ServobenchError
from .messages import (COMMAND_LEVELS, Observation, Setup, parse_controller_start, parse_observe)
from ._wire import finite_numbers


MAX_EPISODES = 64  # controllers kept per job (see the module docstring)


class RemoteController:
    """Base class of a remote controller; subclasses set :attr:`command` and
    implement :meth:`step` (and usually :meth:`reset`)."""

    #: The command level this controller outputs: "wrench", "rotor_thrusts",
    #: "attitude_thrust" or "velocity"; it must match the scenario's
    #: ``controller.command`` for the vehicle.
    command: Optional[str] = None

    def reset(self, setup: Setup) -> None:
        """Once per episode, before the first step: the believed model,
        camera, control period and the first segment's goal."""

    def step(self, obs: Observation) -> Sequence[float]:
        """One control tick: 4 finite numbers at :attr:`command`'s level."""
        raise NotImplementedError(f"{type(self).__name__}.step")


ControllerSpec = Union[type, RemoteController, Callable[[Setup], Any]]


def make_controller(spec: ControllerSpec, setup: Setup):
    """A fresh controller for one vehicle (see the module docstring), checked against its command level."""
    if isinstance(spec, type):
        ctl = spec()
    elif isinstance(spec, RemoteController):
        ctl = copy.deepcopy(spec)
    elif callable(spec):
        ctl = spec(setup)
    else:
        raise TypeError(f"controller: expected a RemoteController class, instance or factory, got {spec!r}")
    level = getattr(ctl, "command", None)
    if level not in COMMAND_LEVELS:
        raise TypeError(f"{type(ctl).__name__}.command: must be one of {', '.join(COMMAND_LEVELS)}, got {level!r}")
    if level != setup.command:
        raise ValueError(f"vehicle {setup.index} ({setup.name}) takes {setup.command} commands, "
                         f"but {type(ctl).__name__} outputs {level}")
    return ctl


class Driver:
    """The lockstep loop of one job: feeds its ``controller_start`` and
    ``observe`` events to controllers and sends their commands."""

    def __init__(self, job, controller: ControllerSpec, numpy: bool = False) -> None:
        self.job = job
        self.spec = controller
        self.numpy = numpy
        # trial -> {vehicle index: controller}, most recently started last
        self.controllers: "collections.OrderedDict[int, Dict[int, Any]]" = collections.OrderedDict()
        self.episodes = 0
        self.ticks = 0

    def handle(self, event: dict) -> bool:
        """One event; False once the job ended (its result event)."""
        t = event["type"]
        if t == "controller_start":
            start = parse_controller_start(event, self.numpy)
            self.episodes += 1
            episode: Dict[int, Any] = {}
            for setup in start.vehicles:
                ctl = make_controller(self.spec, setup)
                ctl.reset(setup)
                episode[setup.index] = ctl
            self.controllers.pop(start.trial, None)
            self.controllers[start.trial] = episode
            while len(self.controllers) > MAX_EPISODES:
                self.controllers.popitem(last=False)
        elif t == "observe":
            obs = parse_observe(event, self.numpy)
            commands = []
            for o in obs.vehicles:
                ctl = self.controllers.get(obs.trial, {}).get(o.index)
                if ctl is None:
                    raise ProtocolError(f"observe: trial {obs.trial} vehicle {o.index} was never started "
                                        "(no controller_start for it)")
                commands.append(finite_numbers(ctl.step(o), 4,
                                               f"{type(ctl).__name__}.step (vehicle {o.index}, tick {obs.tick})"))
            self.job.send_command(obs.trial, obs.tick, commands)
            self.ticks += 1
        elif t == "error":
            raise self.job.errors[-1]
        elif t == "result":
            return False
        return True


def drive(job, controller: ControllerSpec, numpy: bool = False, timeout: Optional[float] = None) -> dict:
    """Drives ``job``'s remote vehicles with ``controller`` until the job
    ends; returns its metrics (``Job.result()``).

    ``numpy=True`` hands out vectors as numpy arrays. ``timeout`` bounds the
    wait for each event (None: forever). If a controller raises, or a
    command is refused, the job is cancelled and the error re-raised.
    """
    driver = Driver(job, controller, numpy)
    try:
        while driver.handle(job.next_event(timeout)):
            pass
    except BaseException:
        if not job.done and not job.client.closed:
            try:
                job.cancel()
            except ServobenchError:
                pass  # it ended meanwhile, or the connection is gone
        raise
    return job.result()
