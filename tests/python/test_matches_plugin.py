"""The Python ibvs_pd flown remotely gives the same flight as the C++ plugin in-process.

examples/plugin_ibvs_pd/paper_sim_ibvs_pd.yaml runs twice: with the plugin
(`servobench run --plugin`), and with its vehicle switched to `type: remote,
command: wrench` and driven by examples/python_ibvs.py through a
servobench-server. The commands are bit-identical (test_ibvs_pd_law.py) and
the lockstep carries every number exactly, so every metric that does not
measure the machine must be equal, to the last bit.

Environment (ctest sets it): SERVOBENCH_SERVER, SERVOBENCH_CLI (the
`servobench` executable) and IBVS_PD_PLUGIN (the plugin module).
"""

import json
import os
import subprocess
import sys
import tempfile
import unittest

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.abspath(os.path.join(HERE, "..", ".."))
sys.path.insert(0, os.path.join(REPO, "client", "python"))
sys.path.insert(0, os.path.join(REPO, "examples"))
sys.path.insert(0, HERE)

import servobench  # noqa: E402
from live_server import LiveServer, lockstep_required, server_path  # noqa: E402

SERVER = server_path()
CLI = os.environ.get("SERVOBENCH_CLI")
PLUGIN = os.environ.get("IBVS_PD_PLUGIN")
SCENARIO = os.path.join(REPO, "examples", "plugin_ibvs_pd", "paper_sim_ibvs_pd.yaml")

# Fields that measure the machine or name the controller.
MACHINE = {"wall_time_s", "realtime_factor", "threads", "solve_us", "controller", "scenario"}


def deterministic(value):
    if isinstance(value, dict):
        return {k: deterministic(v) for k, v in value.items() if k not in MACHINE}
    if isinstance(value, list):
        return [deterministic(v) for v in value]
    return value


@unittest.skipUnless(SERVER and CLI and PLUGIN and os.path.exists(SCENARIO),
                     "needs SERVOBENCH_SERVER, SERVOBENCH_CLI, IBVS_PD_PLUGIN and the example plugin's scenario "
                     "(ctest sets them)")
class MatchesPluginTest(unittest.TestCase):
    def test_same_metrics_as_the_plugin(self):
        with tempfile.TemporaryDirectory() as tmp:
            out = os.path.join(tmp, "plugin.json")
            subprocess.run([CLI, "run", "--plugin", PLUGIN, SCENARIO, "--json", out], check=True,
                           stdout=subprocess.DEVNULL)
            with open(out, encoding="utf-8") as f:
                plugin = json.load(f)
        import python_ibvs
        with open(SCENARIO, encoding="utf-8") as f:
            text = servobench.with_remote_controller(f.read(), "wrench")
        with LiveServer(SERVER) as server, servobench.Client("127.0.0.1", server.port) as c:
            try:
                job = c.submit(text, controller="submitter")
            except servobench.ServobenchError as e:
                if e.code == "unknown_field" and "controller" in e.message and not lockstep_required():
                    self.skipTest(f"this servobench-server has no lockstep remote controllers ({e.message})")
                raise
            remote = c.drive(job, python_ibvs.IbvsPd)   # the defaults = the scenario's params
        self.assertEqual(plugin["vehicles"][0]["status"], "converged")
        self.assertEqual(remote["vehicles"][0]["controller"], "remote")
        self.assertEqual(deterministic(remote), deterministic(plugin))


if __name__ == "__main__":
    # Exit 77 (ctest: skipped, SKIP_RETURN_CODE) when the test was skipped.
    program = unittest.main(exit=False, verbosity=2)
    result = program.result
    if not result.wasSuccessful():
        sys.exit(1)
    sys.exit(77 if result.skipped and len(result.skipped) == result.testsRun else 0)
