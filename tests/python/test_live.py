"""The Python client against a real servobench-server on loopback.

SERVOBENCH_SERVER names the server executable (ctest sets it). The lockstep
tests (remote controllers, the env) need a server that speaks them; against
one that does not (it refuses ``submit.options.controller``) they are
skipped, saying so, unless SERVOBENCH_REQUIRE_LOCKSTEP=1 (ctest sets it when
the tree has the lockstep: there a server without it fails the tests).
"""

import math
import os
import sys
import unittest

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.abspath(os.path.join(HERE, "..", ".."))
sys.path.insert(0, os.path.join(REPO, "client", "python"))
sys.path.insert(0, os.path.join(REPO, "examples"))
sys.path.insert(0, HERE)

import servobench  # noqa: E402
from servobench import Client, JobFailed, RemoteController, ServobenchEnv, ServobenchError  # noqa: E402
from live_server import LiveServer, lockstep_required, server_path  # noqa: E402

SERVER = server_path()

# A short paper_sim-like scenario: one quadrotor hovering at its goal, then a small step.
def scenario(name="live", controller="{type: ibvs_pid}", duration=1.0, step_m=0.05, extra=""):
    return f"""name: {name}
seed: 1
world: {{physics_rate_hz: 1000, control_rate_hz: 100}}
metrics: {{settle_tolerance_px: 2, steady_state_window_s: 0.2, converged_px: 2}}
targets:
  - {{name: tag0, type: square, side_m: 0.3, position_m: [1.3, 0, 1.5], normal_yaw_deg: 180}}
mission:
  - {{name: hold, duration_s: {duration}, goal: {{distance_m: 1.3}}}}
  - {{name: step, duration_s: {duration}, goal: {{distance_m: 1.3, left_m: {step_m}}}}}
vehicles:
  - name: uav0
    target: tag0
    initial: {{goal: {{distance_m: 1.3}}}}
    controller: {controller}
{extra}"""


REMOTE_WRENCH = "{type: remote, command: wrench}"


class Hover(RemoteController):
    command = "wrench"

    def reset(self, setup):
        self.thrust = setup.mass_kg * setup.gravity_mps2

    def step(self, obs):
        return [0.0, 0.0, 0.0, self.thrust]


@unittest.skipUnless(SERVER, "SERVOBENCH_SERVER does not name the servobench-server executable (ctest sets it)")
class LiveTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.server = LiveServer(SERVER).__enter__()

    @classmethod
    def tearDownClass(cls):
        cls.server.__exit__(None, None, None)

    def client(self):
        return Client("127.0.0.1", self.server.port, timeout=60)

    def lockstep_or_skip(self, c):
        """Skips when this server has no remote controllers."""
        try:
            job = c.submit(scenario(controller=REMOTE_WRENCH, duration=0.05), controller="submitter")
        except ServobenchError as e:
            if e.code == "unknown_field" and "controller" in e.message and not lockstep_required():
                self.skipTest(f"this servobench-server has no lockstep remote controllers ({e.message})")
            raise
        c.drive(job, Hover)

    # -- the plain requests -------------------------------------------------

    def test_submit_progress_result_and_stored_result(self):
        with self.client() as c:
            self.assertTrue(c.server.startswith("servobench"))
            progress = []
            job = c.submit(scenario(), seed=3, on_progress=progress.append)
            m = job.result()
            self.assertEqual(m["scenario"], "live")
            self.assertEqual(m["seed"], 3)
            self.assertEqual([v["name"] for v in m["vehicles"]], ["uav0"])
            self.assertEqual([s["name"] for s in m["vehicles"][0]["segments"]], ["hold", "step"])
            self.assertTrue(progress and progress[-1].unit == "ticks")
            self.assertEqual(progress[-1].done, progress[-1].total)
            stored = c.result(job.job_id)
            self.assertTrue(stored.finished)
            self.assertEqual(stored.metrics["vehicles"][0]["segments"], m["vehicles"][0]["segments"])
        with self.client() as other:  # results outlive the connection
            self.assertEqual(other.result(job.job_id).metrics["seed"], 3)

    def test_server_errors_have_code_and_message(self):
        with self.client() as c:
            with self.assertRaises(ServobenchError) as cm:
                c.submit(scenario().replace("name: uav0", "name: uav0\n    body: {mass_kg: -1}"))
            self.assertEqual(cm.exception.code, "scenario_invalid")
            self.assertIn("mass_kg", cm.exception.message)
            for call in (lambda: c.cancel("j-nope"), lambda: c.result("j-nope"), lambda: c.status("j-nope")):
                with self.assertRaises(ServobenchError) as cm:
                    call()
                self.assertEqual(cm.exception.code, "unknown_job")
            # The connection is still usable after errors.
            self.assertIsInstance(c.status(), list)

    def test_status_list_compare(self):
        with self.client() as c:
            a = c.submit(scenario("cmp_a"))
            b = c.submit(scenario("cmp_b", controller="{type: ibvs_pid, ibvs: {gain: 1.0}}"))
            a.result()
            b.result()
            states = {j["job_id"]: j["state"] for j in c.status()}
            self.assertEqual(states[a.job_id], "finished")
            self.assertEqual(c.status(a.job_id)[0]["job_id"], a.job_id)
            listed = c.results(limit=2)
            self.assertEqual([j["job_id"] for j in listed], [b.job_id, a.job_id])  # newest first
            self.assertEqual(listed[0]["scenario"], "cmp_b")
            cmp = c.compare(a.job_id, b.job_id)
        self.assertEqual((cmp["a"]["scenario"], cmp["b"]["scenario"]), ("cmp_a", "cmp_b"))
        (v,) = cmp["vehicles"]
        self.assertEqual(v["name"], "uav0")
        self.assertEqual([s["name"] for s in v["segments"]], ["hold", "step"])
        step = v["segments"][1]["metrics"]["feature_rms_px"]
        self.assertAlmostEqual(step["delta"], step["b"] - step["a"])
        self.assertNotEqual(step["a"], step["b"])  # a different gain flies differently
        self.assertIn("uav0", servobench.format_comparison(cmp))

    def test_cancel(self):
        with self.client() as c:
            job = c.submit(scenario(duration=600.0))
            next(job.progress())
            job.cancel()
            with self.assertRaises(JobFailed) as cm:
                job.result()
            self.assertEqual(cm.exception.code, "cancelled")
            with self.assertRaises(ServobenchError) as cm:
                c.cancel(job.job_id)
            self.assertEqual(cm.exception.code, "bad_field")  # already ended

    def test_montecarlo(self):
        with self.client() as c:
            m = c.submit(scenario(duration=0.1), kind="montecarlo", trials=2).result()
        self.assertEqual(sum(v["trials"] for v in m["per_variant"]), 2)

    # -- lockstep -----------------------------------------------------------

    def test_fly_a_remote_vehicle(self):
        import python_ibvs
        with self.client() as c:
            self.lockstep_or_skip(c)
            m = c.fly(scenario(controller=REMOTE_WRENCH, duration=10.0), python_ibvs.IbvsPd)
        (v,) = m["vehicles"]
        self.assertEqual(v["name"], "uav0")
        self.assertEqual(v["status"], "converged", v)

    def test_every_command_level_flies(self):
        levels = {
            "rotor_thrusts": lambda s: [s.mass_kg * s.gravity_mps2 / 4] * 4,
            "attitude_thrust": lambda s: [0.0, 0.0, 0.0, s.mass_kg * s.gravity_mps2],
            "velocity": lambda s: [0.0, 0.0, 0.0, 0.0],
        }
        with self.client() as c:
            self.lockstep_or_skip(c)
            for level, command in levels.items():
                class Level(RemoteController):
                    def reset(self, setup, command=command):
                        self.value = command(setup)

                    def step(self, obs):
                        return self.value
                Level.command = level
                with self.subTest(level=level):
                    m = c.fly(scenario(controller=f"{{type: remote, command: {level}}}", duration=0.5,
                                       step_m=0.0), Level)
                    self.assertNotIn(m["vehicles"][0]["status"], ("crashed", "diverged", "numerical_error"))

    def test_a_controller_that_raises_cancels_its_job(self):
        class Boom(RemoteController):
            command = "wrench"

            def step(self, obs):
                if obs.tick == 3:
                    raise RuntimeError("boom")
                return [0.0, 0.0, 0.0, 14.715]
        with self.client() as c:
            self.lockstep_or_skip(c)
            job = c.submit(scenario(controller=REMOTE_WRENCH, duration=5.0))
            with self.assertRaisesRegex(RuntimeError, "boom"):
                c.drive(job, Boom)
            for _ in job.events(timeout=30):
                pass
            self.assertEqual(job.state, "cancelled")

    def test_montecarlo_trials_each_get_a_controller(self):
        created = []

        def factory(setup):
            created.append(setup.trial)
            return Hover()
        with self.client() as c:
            self.lockstep_or_skip(c)
            m = c.fly(scenario(controller=REMOTE_WRENCH, duration=0.2), factory, kind="montecarlo", trials=3)
        self.assertEqual(sorted(created), [0, 1, 2])
        self.assertEqual(sum(v["trials"] for v in m["per_variant"]), 3)

    def test_env_episode(self):
        with self.client() as c:
            self.lockstep_or_skip(c)
            env = ServobenchEnv(scenario(controller=REMOTE_WRENCH, duration=0.3), client=c)
            obs, info = env.reset(seed=5)
            self.assertEqual(len(obs), env.observation_space.shape[0])
            self.assertEqual(env.setup.command, "wrench")
            hover = [0.0, 0.0, 0.0, env.setup.mass_kg * env.setup.gravity_mps2]
            steps = 0
            rewards = []
            while True:
                obs, reward, terminated, truncated, info = env.step(hover)
                steps += 1
                rewards.append(reward)
                if terminated or truncated:
                    break
            self.assertTrue(truncated and not terminated, info.get("status"))
            self.assertEqual(steps, 60)   # 0.6 s at 100 Hz: one step per tick
            self.assertEqual(info["metrics"]["seed"], 5)
            self.assertTrue(all(r <= 0.0 and math.isfinite(r) for r in rewards))
            # The second segment moves s*: the error, and so the penalty, grow.
            self.assertLess(min(rewards[30:]), min(rewards[:29]) - 1.0)
            env.close()


if __name__ == "__main__":
    unittest.main()
