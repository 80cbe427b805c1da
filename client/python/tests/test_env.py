"""ServobenchEnv against the fake server: spaces, reset/step, reward, end of episode, seeds."""

import math
import unittest

from servobench import Client, ServobenchEnv, feature_rms_px
from servobench.messages import parse_observation

from .fake_server import FakeServer, controller_start, metrics, observe, observe_vehicle, setup_vehicle, \
    vehicle_metrics

SCENARIO = "name: remote\nvehicles:\n  - name: vehicle0\n    controller: {type: remote, command: wrench}\n"


def episode(peer, job_id, ticks, status="converged", seed=None, valid=None, end="result"):
    s = peer.expect("submit", kind="run")
    want = {} if seed is None else {"seed": seed}
    assert s["options"] == want, (s["options"], want)
    peer.reply(s, "accepted", job_id=job_id)
    peer.send(controller_start(s["id"], job_id, [setup_vehicle(name="vehicle0")]))
    sent = []
    for k in range(ticks):
        peer.send(observe(s["id"], job_id, k, [observe_vehicle(0, k, valid=valid)]))
        if k == ticks - 1 and end == "cancel":
            c = peer.expect("cancel", job_id=job_id)
            peer.reply(c, "cancelled", job_id=job_id)
            peer.reply(s, "result", job_id=job_id, state="cancelled", metrics=None)
            return sent
        sent.append(peer.expect("command", job_id=job_id, tick=k)["commands"])
    peer.reply(s, "result", job_id=job_id, state="finished",
               metrics=metrics("remote", [vehicle_metrics("vehicle0", status=status)]))
    return sent


class EnvTest(unittest.TestCase):
    def test_episode(self):
        sent = []

        def script(peer):
            sent.extend(episode(peer, "e1", ticks=3))
            peer.wait_closed()
        with FakeServer(script) as server, Client("127.0.0.1", server.port) as c:
            env = ServobenchEnv(SCENARIO, client=c)
            space = env.observation_space  # starts the episode; reset() reuses it
            self.assertEqual(space.shape, (4 * 4 + 9,))
            self.assertEqual(space.names[:4], ["ex_0", "ey_0", "depth_m_0", "valid_0"])
            self.assertEqual(env.action_space.names, ["tau_x_nm", "tau_y_nm", "tau_z_nm", "thrust_n"])
            self.assertEqual(env.action_space.low[3], 0.0)
            obs, info = env.reset()
            self.assertEqual(len(obs), 25)
            self.assertTrue(space.contains(obs))
            o0 = observe_vehicle(0, 0)
            f, g = o0["features"][0]["normalized"], o0["desired"][0]["normalized"]
            self.assertEqual(obs[:4], [f[0] - g[0], f[1] - g[1], 1.5, 1.0])
            self.assertEqual(obs[16:19], o0["v_W_mps"])
            self.assertEqual(obs[19:22], o0["rpy_rad"])
            self.assertEqual(info["tick"], 0)
            self.assertEqual(info["job_id"], "e1")
            actions = [[0.0, 0.0, 0.0, 14.0], [0.1, -0.1, 0.0, 15.0], [0.0, 0.0, 0.5, 14.7]]
            obs, reward, terminated, truncated, info = env.step(actions[0])
            self.assertEqual(info["tick"], 1)
            self.assertFalse(terminated or truncated)
            # Reward: minus the RMS pixel error from the normalised coordinates times f.
            o1 = observe_vehicle(0, 1)
            errs = [(700 * (a["normalized"][0] - b["normalized"][0])) ** 2 +
                    (700 * (a["normalized"][1] - b["normalized"][1])) ** 2
                    for a, b in zip(o1["features"], o1["desired"])]
            self.assertAlmostEqual(reward, -math.sqrt(sum(errs) / 4), places=12)
            self.assertEqual(reward, -info["feature_rms_px"])
            env.step(actions[1])
            obs_last, reward, terminated, truncated, info = env.step(actions[2])
            # The mission ran out: truncated, no penalty, the last observation again.
            self.assertEqual((reward, terminated, truncated), (0.0, False, True))
            self.assertEqual(info["status"], "converged")
            self.assertEqual(info["metrics"]["scenario"], "remote")
            self.assertEqual(info["tick"], 2)
            with self.assertRaises(RuntimeError):
                env.step(actions[0])
            env.close()
            self.assertFalse(c.closed)  # a client passed in stays open
        self.assertEqual(sent, [[a] for a in actions])
        self.assertEqual([m["type"] for m in server.received].count("submit"), 1)

    def test_crash_terminates_with_penalty(self):
        def script(peer):
            episode(peer, "e1", ticks=2, status="crashed")
            peer.wait_closed()
        with FakeServer(script) as server, Client("127.0.0.1", server.port) as c:
            env = ServobenchEnv(SCENARIO, client=c, crash_penalty=50.0)
            env.reset()
            env.step([0, 0, 0, 0])
            _, reward, terminated, truncated, info = env.step([0, 0, 0, 0])
            self.assertEqual((reward, terminated, truncated, info["status"]), (-50.0, True, False, "crashed"))

    def test_no_valid_feature_costs_the_image_diagonal(self):
        def script(peer):
            episode(peer, "e1", ticks=2, valid=[False] * 4)
            peer.wait_closed()
        with FakeServer(script) as server, Client("127.0.0.1", server.port) as c:
            env = ServobenchEnv(SCENARIO, client=c)
            obs, _ = env.reset()
            self.assertEqual(obs[:16], [0.0] * 16)
            _, reward, _, _, info = env.step([0, 0, 0, 14])
            self.assertEqual(reward, -math.hypot(1280, 720))
            self.assertIsNone(info["feature_rms_px"])
            self.assertTrue(env.step([0, 0, 0, 14])[3])

    def test_seeds_and_reset_cancels_a_running_episode(self):
        def script(peer):
            episode(peer, "e1", ticks=2, seed=11, end="cancel")   # reset() mid-episode cancels it
            episode(peer, "e2", ticks=1, seed=12)
            episode(peer, "e3", ticks=1, seed=5, end="cancel")  # close() cancels it
            peer.wait_closed()
        with FakeServer(script) as server:
            env = ServobenchEnv(SCENARIO, port=server.port)   # its own client
            env.reset(seed=11)
            env.step([0, 0, 0, 14])
            _, info = env.reset()            # seed 12
            self.assertEqual(info["job_id"], "e2")
            self.assertTrue(env.step([0, 0, 0, 14])[3])
            env.reset(seed=5)
            env.close()
            self.assertTrue(env.client.closed)

    def test_two_remote_vehicles_are_refused(self):
        def script(peer):
            s = peer.expect("submit")
            peer.reply(s, "accepted", job_id="j")
            peer.send(controller_start(s["id"], "j", [setup_vehicle(0), setup_vehicle(1, "vehicle1")]))
            c = peer.expect("cancel", job_id="j")
            peer.reply(c, "cancelled", job_id="j")
            peer.reply(s, "result", job_id="j", state="cancelled", metrics=None)
            peer.wait_closed()
        with FakeServer(script) as server, Client("127.0.0.1", server.port) as c:
            env = ServobenchEnv(SCENARIO, client=c)
            with self.assertRaisesRegex(ValueError, "exactly one remote vehicle"):
                env.reset()

    def test_numpy_observations(self):
        try:
            import numpy as np
        except ImportError:
            self.skipTest("numpy is not installed (Debian: python3-numpy)")

        def script(peer):
            episode(peer, "e1", ticks=2)
            peer.wait_closed()
        with FakeServer(script) as server, Client("127.0.0.1", server.port) as c:
            env = ServobenchEnv(SCENARIO, client=c, numpy=True)
            obs, _ = env.reset()
            self.assertIsInstance(obs, np.ndarray)
            self.assertEqual(obs.shape, env.observation_space.shape)
            obs, reward, _, _, _ = env.step(np.array([0.0, 0.0, 0.0, 14.0]))
            self.assertIsInstance(obs, np.ndarray)
            self.assertLess(reward, 0.0)
            self.assertTrue(env.step(np.array([0.0, 0.0, 0.0, 14.0]))[3])


class RewardTest(unittest.TestCase):
    def test_feature_rms_px_uses_valid_points_only(self):
        v = observe_vehicle(0, 0, valid=[True, False, True, False])
        o = parse_observation(v, 0, 0, 0.0, "v")
        from servobench.messages import Intrinsics
        rms = feature_rms_px(o, Intrinsics(100.0, 200.0, 0, 0, 10, 10))
        e = [(100 * (v["features"][i]["normalized"][0] - v["desired"][i]["normalized"][0])) ** 2 +
             (200 * (v["features"][i]["normalized"][1] - v["desired"][i]["normalized"][1])) ** 2 for i in (0, 2)]
        self.assertAlmostEqual(rms, math.sqrt(sum(e) / 2), places=12)


if __name__ == "__main__":
    unittest.main()
