"""servobench: a Python client for the servobench server (standard library only).

* :class:`Client` -- submit scenarios, follow jobs, status/cancel/results/compare;
* :class:`RemoteController` and ``Client.fly`` -- fly ``type: remote``
  vehicles with a Python controller, in lockstep with the simulation;
* :class:`ServobenchEnv` -- one remote vehicle behind the Gymnasium method
  shapes (``reset``/``step``), without depending on Gymnasium.

The protocol is server/PROTOCOL.md; the guide is client/python/README.md.
"""

__version__ = "0.1.0"

from .errors import ConnectionClosed, JobFailed, ProtocolError, ServobenchError, Timeout  # noqa: E402
from .messages import (COMMAND_FIELDS, COMMAND_LEVELS, Feature, Goal, Intrinsics, Observation,  # noqa: E402
                       Setup, feature_rms_px)
from .client import Client, Job, JobResult, Progress, read_scenario  # noqa: E402
from .controller import RemoteController, drive  # noqa: E402
from .compare import compare_metrics, format_comparison  # noqa: E402
from .scenario import with_remote_controller  # noqa: E402
from .env import Box, ServobenchEnv  # noqa: E402

__all__ = [
    "__version__", "Client", "Job", "JobResult", "Progress", "read_scenario",
    "ServobenchError", "JobFailed", "ProtocolError", "ConnectionClosed", "Timeout",
    "RemoteController", "drive", "Setup", "Observation", "Feature", "Goal", "Intrinsics",
    "COMMAND_LEVELS", "COMMAND_FIELDS", "feature_rms_px",
    "compare_metrics", "format_comparison", "with_remote_controller",
    "ServobenchEnv", "Box",
]
