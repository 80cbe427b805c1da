"""The lockstep loop against the fake server: controller_start, observe,
command; one controller per vehicle and trial; failures cancel the job."""

import math
import unittest

import servobench
from servobench import Client, ProtocolError, RemoteController, ServobenchError

from .fake_server import FakeServer, controller_start, metrics, observe, observe_vehicle, setup_vehicle

SCENARIO = "name: remote\nvehicles:\n  - name: vehicle0\n    controller: {type: remote, command: wrench}\n"


class Recorder(RemoteController):
    """A deterministic law of the observation, so the fake server can check each command."""
    command = "wrench"
    created = []

    def __init__(self, scale=1.0):
        self.scale = scale
        self.setup = None
        self.steps = []
        Recorder.created.append(self)

    def reset(self, setup):
        assert self.setup is None, "reset twice"
        self.setup = setup

    def step(self, obs):
        self.steps.append(obs)
        return expected_command(self.setup.mass_kg, obs.raw, obs.tick, self.scale)


def expected_command(mass, vehicle_json, tick, scale=1.0):
    f0 = vehicle_json["features"][0]["normalized"]
    return [scale * f0[0], -f0[1], 0.001 * tick, mass * 9.81 + vehicle_json["v_W_mps"][0]]


def run_job(peer, vehicles, ticks, job_id="j-1", trial=0, check=True, result=True, observed=None):
    """Plays one episode: controller_start, then per tick an observe and the expected command."""
    s = peer.expect("submit")
    assert "controller" not in s["options"], s
    peer.reply(s, "accepted", job_id=job_id)
    peer.send(controller_start(s["id"], job_id, vehicles, trial))
    masses = {v["index"]: v["setup"]["mass_kg"] for v in vehicles}
    for k in range(ticks):
        obs_vehicles = [observe_vehicle(v["index"], k) for v in vehicles
                        if observed is None or v["index"] in observed(k)]
        peer.send(observe(s["id"], job_id, k, obs_vehicles, trial))
        c = peer.expect("command", job_id=job_id, trial=trial, tick=k)
        if check:
            want = [expected_command(masses[v["index"]], v, k) for v in obs_vehicles]
            assert c["commands"] == want, (c["commands"], want)
    if result:
        peer.reply(s, "result", job_id=job_id, state="finished", metrics=metrics("remote"))
    return s


class FlyTest(unittest.TestCase):
    def setUp(self):
        Recorder.created = []

    def test_fly_one_vehicle(self):
        def script(peer):
            run_job(peer, [setup_vehicle()], ticks=5)
            peer.wait_closed()
        progress = []
        with FakeServer(script) as server, Client("127.0.0.1", server.port) as c:
            m = c.fly(SCENARIO, Recorder, on_progress=progress.append)
        self.assertEqual(m["scenario"], "remote")
        (ctl,) = Recorder.created
        self.assertEqual(len(ctl.steps), 5)
        s = ctl.setup
        self.assertEqual((s.index, s.name, s.command, s.trial), (0, "vehicle0", "wrench", 0))
        self.assertEqual(s.mass_kg, 1.5)
        self.assertEqual(s.R_BC[1], [-1.0, 0.0, 0.0])
        self.assertEqual(s.intrinsics.width_px, 1280)
        self.assertEqual(len(s.goal), 4)
        self.assertEqual(s.goal[0].depth_m, 1.3)
        o = ctl.steps[2]
        self.assertEqual((o.tick, o.trial, o.time_s), (2, 0, 0.02))
        self.assertEqual(o.q_WB[0], math.cos(0.01))
        self.assertTrue(o.features[0].valid)
        self.assertIsInstance(o.p_W_m, list)

    def test_commands_are_sent_bit_exactly(self):
        values = [0.1 + 0.2, 1 / 3, -2.5e-310, 14.715000000000002]

        class Exact(RemoteController):
            command = "wrench"

            def step(self, obs):
                return values

        def script(peer):
            s = peer.expect("submit")
            peer.reply(s, "accepted", job_id="j")
            peer.send(controller_start(s["id"], "j", [setup_vehicle()]))
            peer.send(observe(s["id"], "j", 0, [observe_vehicle()]))
            c = peer.expect("command")
            assert c["commands"] == [values], c
            assert [x.hex() for x in c["commands"][0]] == [x.hex() for x in values]
            peer.reply(s, "result", job_id="j", state="finished", metrics=metrics())
            peer.wait_closed()
        with FakeServer(script) as server, Client("127.0.0.1", server.port) as c:
            c.fly(SCENARIO, Exact)

    def test_one_controller_per_vehicle_from_a_prototype_and_a_factory(self):
        vehicles = [setup_vehicle(0, "a", mass=1.5), setup_vehicle(1, "b", mass=2.0)]

        def script(peer):
            # vehicle 0 drops out after tick 2 (crashed): the observe holds vehicle 1 only.
            for job in ("j-p", "j-f"):
                run_job(peer, vehicles, ticks=5, job_id=job, observed=lambda k: {0, 1} if k < 3 else {1})
            peer.wait_closed()
        prototype = Recorder(scale=1.0)
        Recorder.created = []
        setups = []

        def factory(setup):
            setups.append(setup)
            return Recorder()
        with FakeServer(script) as server, Client("127.0.0.1", server.port) as c:
            c.fly(SCENARIO, prototype)
            self.assertIsNone(prototype.setup)  # the prototype itself is never used
            self.assertEqual(prototype.steps, [])
            copies = [r for r in Recorder.created]  # deepcopy does not call __init__
            self.assertEqual(copies, [])
            c.fly(SCENARIO, factory)
        self.assertEqual([(s.index, s.name, s.mass_kg) for s in setups], [(0, "a", 1.5), (1, "b", 2.0)])
        a, b = Recorder.created
        self.assertEqual([o.tick for o in a.steps], [0, 1, 2])
        self.assertEqual([o.tick for o in b.steps], [0, 1, 2, 3, 4])

    def test_montecarlo_trials_interleave_with_their_own_controllers(self):
        def script(peer):
            s = peer.expect("submit", kind="montecarlo")
            assert s["options"] == {"trials": 2}, s
            peer.reply(s, "accepted", job_id="mc")
            peer.send(controller_start(s["id"], "mc", [setup_vehicle(mass=1.0)], trial=0))
            peer.send(controller_start(s["id"], "mc", [setup_vehicle(mass=3.0)], trial=1))
            order = [(0, 0), (1, 0), (1, 1), (0, 1), (1, 2), (0, 2)]
            for trial, k in order:
                peer.send(observe(s["id"], "mc", k, [observe_vehicle(0, k)], trial=trial))
                c = peer.expect("command", trial=trial, tick=k)
                mass = 1.0 if trial == 0 else 3.0
                assert c["commands"] == [expected_command(mass, observe_vehicle(0, k), k)], c
            peer.send({"type": "progress", "id": s["id"], "job_id": "mc", "done": 2, "total": 2, "unit": "trials"})
            peer.reply(s, "result", job_id="mc", state="finished", metrics={"per_variant": [{"name": "baseline"}]})
            peer.wait_closed()
        with FakeServer(script) as server, Client("127.0.0.1", server.port) as c:
            m = c.fly(SCENARIO, Recorder, kind="montecarlo", trials=2)
        self.assertEqual(m["per_variant"][0]["name"], "baseline")
        t0, t1 = Recorder.created
        self.assertEqual((t0.setup.trial, t1.setup.trial), (0, 1))
        self.assertEqual([o.tick for o in t1.steps], [0, 1, 2])

    def test_nulls_are_nan_and_variants_get_fresh_controllers(self):
        def script(peer):
            s = peer.expect("submit", kind="montecarlo")
            peer.reply(s, "accepted", job_id="mc")
            for variant, mass in ((0, 1.0), (1, 2.0)):   # trial 0 of two variants, one after the other
                start = controller_start(s["id"], "mc", [setup_vehicle(mass=mass)], trial=0)
                start["variant"] = variant
                peer.send(start)
                v = observe_vehicle(0, 0)
                v["features"][2].update({"pixel_px": [None, None], "depth_m": None, "valid": False})
                peer.send(observe(s["id"], "mc", 0, [v]))
                c = peer.expect("command", trial=0, tick=0)
                assert c["commands"][0][3] == mass * 9.81 + v["v_W_mps"][0], c
            peer.reply(s, "result", job_id="mc", state="finished", metrics={"per_variant": []})
            peer.wait_closed()
        with FakeServer(script) as server, Client("127.0.0.1", server.port) as c:
            c.fly(SCENARIO, Recorder, kind="montecarlo")
        a, b = Recorder.created
        self.assertEqual((a.setup.variant, b.setup.variant), (0, 1))
        self.assertEqual((len(a.steps), len(b.steps)), (1, 1))
        f = a.steps[0].features[2]
        self.assertTrue(math.isnan(f.pixel_px[0]) and math.isnan(f.depth_m))
        self.assertFalse(f.valid)

    def test_attach(self):
        def script(peer):
            s = peer.expect("submit")
            assert s["options"] == {"controller": "attach", "detach": True}, s
            peer.reply(s, "accepted", job_id="j-a")
            a = peer.expect("attach", job_id="j-a")
            peer.reply(a, "attached", job_id="j-a")
            peer.send({"type": "progress", "id": s["id"], "job_id": "j-a", "done": 0, "total": 3, "unit": "ticks"})
            peer.send(controller_start(a["id"], "j-a", [setup_vehicle()]))
            for k in range(3):
                peer.send(observe(a["id"], "j-a", k, [observe_vehicle(0, k)]))
                peer.expect("command", job_id="j-a", tick=k)
            peer.reply(s, "result", job_id="j-a", state="finished", metrics=metrics())
            peer.wait_closed()
        with FakeServer(script) as server, Client("127.0.0.1", server.port) as c:
            job = c.submit(SCENARIO, controller="attach", detach=True)
            attached = c.attach(job.job_id)
            self.assertEqual(c.drive(attached, Recorder)["scenario"], "fake")
            # The result reached the submitted Job too (same connection, same job).
            self.assertEqual(job.result()["scenario"], "fake")

    def test_progress_of_a_job_waiting_for_commands_says_so(self):
        def script(peer):
            s = peer.expect("submit")
            peer.reply(s, "accepted", job_id="j")
            peer.send(controller_start(s["id"], "j", [setup_vehicle()]))
            peer.wait_closed()
        with FakeServer(script) as server, Client("127.0.0.1", server.port) as c:
            job = c.submit(SCENARIO)
            with self.assertRaises(ServobenchError) as cm:
                job.result()
            self.assertEqual(cm.exception.code, "controller_required")


class FailureTest(unittest.TestCase):
    """Each failure raises, and the client cancels the job on the server."""

    def expect_cancel(self, peer, s, job_id="j"):
        c = peer.expect("cancel", job_id=job_id)
        peer.reply(c, "cancelled", job_id=job_id)
        peer.reply(s, "result", job_id=job_id, state="cancelled", metrics=None)
        peer.wait_closed()

    def fly_failing(self, controller, vehicle_json=None, setup_json=None, exc=ValueError):
        def script(peer):
            s = peer.expect("submit")
            peer.reply(s, "accepted", job_id="j")
            peer.send(controller_start(s["id"], "j", [setup_json or setup_vehicle()]))
            peer.send(observe(s["id"], "j", 0, [vehicle_json or observe_vehicle()]))
            self.expect_cancel(peer, s)
        with FakeServer(script) as server, Client("127.0.0.1", server.port) as c:
            with self.assertRaises(exc) as cm:
                c.fly(SCENARIO, controller)
        return cm.exception

    def test_level_mismatch(self):
        class Velocity(RemoteController):
            command = "velocity"

            def step(self, obs):
                return [0, 0, 0, 0]
        e = self.fly_failing(Velocity)
        self.assertIn("takes wrench commands, but Velocity outputs velocity", str(e))

    def test_undeclared_level(self):
        class NoLevel(RemoteController):
            def step(self, obs):
                return [0, 0, 0, 0]
        self.assertIn("command: must be one of", str(self.fly_failing(NoLevel, exc=TypeError)))

    def test_controller_raises(self):
        class Boom(RemoteController):
            command = "wrench"

            def step(self, obs):
                raise RuntimeError("law exploded")
        self.assertEqual(str(self.fly_failing(Boom, exc=RuntimeError)), "law exploded")

    def test_non_finite_and_wrong_size_commands(self):
        for bad, pattern in (([0, 0, float("nan"), 1], r"\[2\]: must be finite"), ([0, 0, 1], "expected 4"),
                             (None, "expected 4 numbers")):
            class Bad(RemoteController):
                command = "wrench"

                def step(self, obs, bad=bad):
                    return bad
            with self.subTest(bad=bad):
                self.assertRegex(str(self.fly_failing(Bad)), pattern)

    def test_malformed_observe(self):
        v = observe_vehicle()
        del v["p_W_m"]
        e = self.fly_failing(Recorder, vehicle_json=v, exc=ProtocolError)
        self.assertIn("observe.vehicles[0].p_W_m: missing required field", e.message)
        v = observe_vehicle()
        v["features"][1]["normalized"] = [0.1]
        e = self.fly_failing(Recorder, vehicle_json=v, exc=ProtocolError)
        self.assertIn("observe.vehicles[0].features[1].normalized: expected 2 numbers", e.message)
        v = observe_vehicle()
        v["features"][0]["valid"] = 1
        self.assertIn("expected a boolean", self.fly_failing(Recorder, vehicle_json=v, exc=ProtocolError).message)

    def test_null_where_an_integer_or_array_belongs(self):
        v = observe_vehicle()
        v["segment"] = None
        self.assertIn("segment: expected an integer, got null",
                      self.fly_failing(Recorder, vehicle_json=v, exc=ProtocolError).message)
        v = observe_vehicle()
        v["features"] = None
        self.assertIn("features: expected an array, got null",
                      self.fly_failing(Recorder, vehicle_json=v, exc=ProtocolError).message)

    def test_malformed_controller_start(self):
        v = setup_vehicle()
        v["setup"]["R_BC"] = [[1, 0, 0], [0, 1, 0]]
        e = self.fly_failing(Recorder, setup_json=v, exc=ProtocolError)
        self.assertIn("R_BC: expected 3 rows", e.message)
        v = setup_vehicle()
        v["command"] = "thrust_vectoring"
        self.assertIn("unknown level", self.fly_failing(Recorder, setup_json=v, exc=ProtocolError).message)

    def test_observe_of_a_vehicle_never_started(self):
        e = self.fly_failing(Recorder, vehicle_json=observe_vehicle(index=3), exc=ProtocolError)
        self.assertIn("vehicle 3 was never started", e.message)

    def test_server_refuses_a_command(self):
        def script(peer):
            s = peer.expect("submit")
            peer.reply(s, "accepted", job_id="j")
            peer.send(controller_start(s["id"], "j", [setup_vehicle()]))
            peer.send(observe(s["id"], "j", 0, [observe_vehicle()]))
            c = peer.expect("command")
            peer.error(c, "bad_field", "command.tick: expected 0, got 1")
            # The job ends controller_error; the client's cancel comes too late.
            peer.reply(s, "result", job_id="j", state="finished", metrics=metrics())
            c = peer.expect("cancel", job_id="j")
            peer.error(c, "bad_field", "cancel.job_id: job 'j' already ended (finished)")
            peer.wait_closed()
        with FakeServer(script) as server, Client("127.0.0.1", server.port) as c:
            with self.assertRaises(ServobenchError) as cm:
                c.fly(SCENARIO, Recorder)
        self.assertEqual(cm.exception.code, "bad_field")
        self.assertIn("command.tick", cm.exception.message)

    def test_connection_lost_mid_episode(self):
        def script(peer):
            s = peer.expect("submit")
            peer.reply(s, "accepted", job_id="j")
            peer.send(controller_start(s["id"], "j", [setup_vehicle()]))
            peer.close()
        with FakeServer(script) as server, Client("127.0.0.1", server.port) as c:
            with self.assertRaises(servobench.ConnectionClosed):
                c.fly(SCENARIO, Recorder)


class NumpyTest(unittest.TestCase):
    def test_numpy_arrays_when_asked(self):
        try:
            import numpy as np
        except ImportError:
            self.skipTest("numpy is not installed (Debian: python3-numpy); the list path is tested elsewhere")

        class Arrays(RemoteController):
            command = "wrench"
            seen = []

            def reset(self, setup):
                assert isinstance(setup.R_BC, np.ndarray) and setup.R_BC.shape == (3, 3)
                self.m = setup.mass_kg

            def step(self, obs):
                Arrays.seen.append(obs)
                return np.array([0.0, 0.0, 0.0, self.m * 9.81])

        def script(peer):
            s = peer.expect("submit")
            peer.reply(s, "accepted", job_id="j")
            peer.send(controller_start(s["id"], "j", [setup_vehicle()]))
            peer.send(observe(s["id"], "j", 0, [observe_vehicle()]))
            c = peer.expect("command")
            assert c["commands"] == [[0.0, 0.0, 0.0, 1.5 * 9.81]], c
            peer.reply(s, "result", job_id="j", state="finished", metrics=metrics())
            peer.wait_closed()
        with FakeServer(script) as server, Client("127.0.0.1", server.port) as c:
            c.fly(SCENARIO, Arrays, numpy=True)
        o = Arrays.seen[0]
        self.assertIsInstance(o.v_W_mps, np.ndarray)
        self.assertIsInstance(o.features[0].normalized, np.ndarray)


if __name__ == "__main__":
    unittest.main()
