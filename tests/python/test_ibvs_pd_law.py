"""examples/python_ibvs.py computes bit-identical commands to the C++ law
examples/plugin_ibvs_pd/ibvs_pd_law.h.

Random and edge cases (too few or invalid points, a singular configuration,
depths <= 0, non-finite inputs, yaw wrap-around, speed, tilt and thrust
limits) go through the Python controller (IbvsPd.step on an Observation,
as fly() calls it) and through ibvs_pd_law_check, a C++ program built
with the plugin's flags around the header; every output double must have
the same bits. IBVS_PD_LAW_CHECK names that program (ctest sets it).
"""

import math
import os
import random
import subprocess
import sys
import unittest

REPO = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
sys.path.insert(0, os.path.join(REPO, "examples"))
sys.path.insert(0, os.path.join(REPO, "client", "python"))

import python_ibvs  # noqa: E402
from servobench.messages import Feature, Goal, Intrinsics, Observation, Setup  # noqa: E402

CHECK = os.environ.get("IBVS_PD_LAW_CHECK")


def quaternion(roll, pitch, yaw):
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return [cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy]


FORWARD = [[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]]  # camera looking along body x


def rotation(rng):
    """A random rotation matrix (rows) from a random quaternion."""
    q = [rng.gauss(0, 1) for _ in range(4)]
    n = math.sqrt(sum(v * v for v in q))
    q = [v / n for v in q]
    return python_ibvs.rotation_from_quaternion(q)


def make_case(rng, kind):
    gains = {"gain": rng.choice([0.5, rng.uniform(0.1, 2.0)]), "kv": rng.choice([2.0, rng.uniform(0.5, 6.0)]),
             "kp_att": [100.0, 100.0, 16.0] if rng.random() < 0.5 else [rng.uniform(1, 200) for _ in range(3)],
             "kd_att": [16.0, 16.0, 8.0] if rng.random() < 0.5 else [rng.uniform(0, 30) for _ in range(3)],
             "max_tilt_rad": rng.choice([20.0, rng.uniform(1.0, 60.0)]) * python_ibvs.DEG_TO_RAD,
             "max_speed_mps": rng.choice([1.0, rng.uniform(0.05, 3.0)])}
    vehicle = {"mass_kg": rng.choice([1.5, rng.uniform(0.3, 5.0)]),
               "inertia_kgm2": [0.034, 0.046, 0.098] if rng.random() < 0.5 else [rng.uniform(0.005, 0.2)
                                                                                for _ in range(3)],
               "gravity_mps2": 9.81, "R_BC": FORWARD if rng.random() < 0.7 else rotation(rng)}
    tilt = 0.7 if kind == "aggressive" else 0.2
    rpy = [rng.uniform(-tilt, tilt), rng.uniform(-tilt, tilt),
           rng.choice([rng.uniform(-math.pi, math.pi), math.pi - 1e-9, -math.pi + 1e-12])]
    speed = 5.0 if kind == "aggressive" else 0.5
    state = {"v_W_mps": [rng.uniform(-speed, speed) for _ in range(3)], "q_WB": quaternion(*rpy), "rpy_rad": rpy,
             "omega_B_radps": [rng.uniform(-2, 2) for _ in range(3)],
             "goal_yaw_rad": rng.choice([0.0, rng.uniform(-math.pi, math.pi), -rpy[2]])}
    n = rng.choice([4, 4, 4, 5, 8, 3, 0])
    depth = rng.uniform(0.5, 4.0)
    points = []
    for i in range(n):
        gx, gy = rng.uniform(-0.3, 0.3), rng.uniform(-0.2, 0.2)
        err = 0.3 if kind == "aggressive" else 0.05
        points.append([gx + rng.uniform(-err, err), gy + rng.uniform(-err, err), depth + rng.uniform(-0.2, 0.2),
                       gx, gy, rng.random() > 0.1])
    if kind == "singular" and n:
        for p in points:
            p[:5] = points[0][:5]   # every point the same: L^T L has rank 2
            p[5] = True
    if kind == "bad_depth" and n:
        points[rng.randrange(n)][2] = rng.choice([0.0, -1.0, math.inf, math.nan])
    if kind == "nan" and n:
        points[rng.randrange(n)][rng.randrange(5)] = rng.choice([math.nan, math.inf, -math.inf])
    return gains, vehicle, state, [tuple(p) for p in points]


def encode(case):
    gains, vehicle, state, points = case
    values = [gains["gain"], gains["kv"], *gains["kp_att"], *gains["kd_att"], gains["max_tilt_rad"],
              gains["max_speed_mps"], vehicle["mass_kg"], *vehicle["inertia_kgm2"], vehicle["gravity_mps2"],
              *[v for row in vehicle["R_BC"] for v in row], *state["v_W_mps"], *state["q_WB"], *state["rpy_rad"],
              *state["omega_B_radps"], state["goal_yaw_rad"], float(len(points))]
    for p in points:
        values += [p[0], p[1], p[2], p[3], p[4], 1.0 if p[5] else 0.0]
    return " ".join(float(v).hex() for v in values)


def bits(x):
    return "nan" if math.isnan(x) else float(x).hex()


def parse_c_double(token):
    t = token.lower().lstrip("+")
    if t.lstrip("-") in ("nan", "inf", "infinity"):
        return float(t)
    return float.fromhex(t)


def python_outputs(case):
    """Through the controller class, as fly() runs it (and the law's own outputs for v_c, v_ref)."""
    gains, vehicle, state, points = case
    ctl = python_ibvs.IbvsPd(gain=gains["gain"], kv=gains["kv"], kp_att=gains["kp_att"], kd_att=gains["kd_att"],
                             max_speed_mps=gains["max_speed_mps"])
    ctl.gains["max_tilt_rad"] = gains["max_tilt_rad"]  # the case's radians exactly
    ctl.reset(Setup(index=0, name="v", command="wrench", trial=0, mass_kg=vehicle["mass_kg"],
                    inertia_kgm2=vehicle["inertia_kgm2"], gravity_mps2=vehicle["gravity_mps2"],
                    R_BC=vehicle["R_BC"], p_BC_m=[0.0, 0.0, 0.0],
                    intrinsics=Intrinsics(700.0, 700.0, 640.0, 360.0, 1280, 720), control_period_s=0.01,
                    num_points=len(points), goal=[], goal_yaw_rad=0.0))
    obs = Observation(index=0, trial=0, tick=0, time_s=0.0,
                      features=[Feature([0.0, 0.0], [p[0], p[1]], p[2], p[5]) for p in points],
                      desired=[Goal([p[3], p[4]], 1.0) for p in points], segment=0, goal_changed=False,
                      goal_yaw_rad=state["goal_yaw_rad"], p_W_m=[0.0, 0.0, 0.0], v_W_mps=state["v_W_mps"],
                      q_WB=state["q_WB"], rpy_rad=state["rpy_rad"], omega_B_radps=state["omega_B_radps"],
                      specific_force_B_mps2=[0.0, 0.0, 9.81], last_command=[0.0] * 4)
    command = ctl.step(obs)
    wrench, v_c, v_ref, used, servoing = python_ibvs.ibvs_pd_step(ctl.gains, ctl.vehicle, points, state)
    assert [bits(a) for a in command] == [bits(b) for b in wrench]
    return [bits(v) for v in (*wrench, *v_c, *v_ref)] + [str(used), "1" if servoing else "0"]


class LawTest(unittest.TestCase):
    def test_hover_at_the_goal(self):
        # Features at the goal, at rest, level: no torque, thrust = m g.
        case = ({"gain": 0.5, "kv": 2.0, "kp_att": [100.0, 100.0, 16.0], "kd_att": [16.0, 16.0, 8.0],
                 "max_tilt_rad": 20 * python_ibvs.DEG_TO_RAD, "max_speed_mps": 1.0},
                {"mass_kg": 1.5, "inertia_kgm2": [0.034, 0.046, 0.098], "gravity_mps2": 9.81, "R_BC": FORWARD},
                {"v_W_mps": [0.0] * 3, "q_WB": [1.0, 0.0, 0.0, 0.0], "rpy_rad": [0.0] * 3,
                 "omega_B_radps": [0.0] * 3, "goal_yaw_rad": 0.0},
                [(x, y, 1.3, x, y, True) for x, y in ((-0.1, -0.1), (0.1, -0.1), (0.1, 0.1), (-0.1, 0.1))])
        gains, vehicle, state, points = case
        wrench, v_c, v_ref, used, servoing = python_ibvs.ibvs_pd_step(gains, vehicle, points, state)
        self.assertEqual(wrench, [0.0, 0.0, 0.0, 1.5 * 9.81])
        self.assertEqual((used, servoing), (4, True))
        self.assertEqual(v_ref, [0.0, 0.0, 0.0])

    def test_features_right_of_the_goal_turn_and_fly_toward_them(self):
        # The target appears right of where it should be (x > x*): the camera
        # must move right (+x_C = -y_B): roll right (roll* > 0 accelerates -y
        # in W for yaw 0) and the velocity reference points to -y.
        pts = [(x + 0.05, y, 1.3, x, y, True) for x, y in ((-0.1, -0.1), (0.1, -0.1), (0.1, 0.1), (-0.1, 0.1))]
        gains = {"gain": 0.5, "kv": 2.0, "kp_att": [100.0, 100.0, 16.0], "kd_att": [16.0, 16.0, 8.0],
                 "max_tilt_rad": 0.35, "max_speed_mps": 1.0}
        vehicle = {"mass_kg": 1.5, "inertia_kgm2": [0.034, 0.046, 0.098], "gravity_mps2": 9.81, "R_BC": FORWARD}
        state = {"v_W_mps": [0.0] * 3, "q_WB": [1.0, 0.0, 0.0, 0.0], "rpy_rad": [0.0] * 3,
                 "omega_B_radps": [0.0] * 3, "goal_yaw_rad": 0.0}
        wrench, v_c, v_ref, _, _ = python_ibvs.ibvs_pd_step(gains, vehicle, pts, state)
        self.assertLess(v_ref[1], 0.0)
        self.assertGreater(wrench[0], 0.0)  # positive roll torque

    def test_too_few_points_hold_position(self):
        state = {"v_W_mps": [0.5, 0.0, 0.0], "q_WB": [1.0, 0.0, 0.0, 0.0], "rpy_rad": [0.0] * 3,
                 "omega_B_radps": [0.0] * 3, "goal_yaw_rad": 0.0}
        gains = {"gain": 0.5, "kv": 2.0, "kp_att": [100.0, 100.0, 16.0], "kd_att": [16.0, 16.0, 8.0],
                 "max_tilt_rad": 0.35, "max_speed_mps": 1.0}
        vehicle = {"mass_kg": 1.5, "inertia_kgm2": [0.034, 0.046, 0.098], "gravity_mps2": 9.81, "R_BC": FORWARD}
        pts = [(0.0, 0.0, 1.0, 0.1, 0.1, True)] * 3
        wrench, v_c, v_ref, used, servoing = python_ibvs.ibvs_pd_step(gains, vehicle, pts, state)
        self.assertEqual((v_c, used, servoing), ([0.0] * 6, 3, False))
        self.assertLess(wrench[1], 0.0)  # moving +x with v_ref 0: pitch back (negative pitch torque)

    @unittest.skipUnless(CHECK, "IBVS_PD_LAW_CHECK is not set: ctest sets it to the built ibvs_pd_law_check "
                                "(registered when examples/plugin_ibvs_pd/ibvs_pd_law.h exists)")
    def test_bit_identical_to_the_cpp_law(self):
        rng = random.Random(20240501)
        kinds = ["nominal"] * 6 + ["aggressive"] * 2 + ["singular", "bad_depth", "nan"]
        cases = [make_case(rng, rng.choice(kinds)) for _ in range(3000)]
        text = "\n".join(encode(c) for c in cases) + "\n"
        out = subprocess.run([CHECK], input=text, capture_output=True, text=True, check=True).stdout.splitlines()
        self.assertEqual(len(out), len(cases))
        servoing = saturated = 0
        for i, (case, line) in enumerate(zip(cases, out)):
            tokens = line.split()
            cpp = [bits(parse_c_double(t)) for t in tokens[:13]] + tokens[13:]
            py = python_outputs(case)
            if py != cpp:
                self.fail(f"case {i} differs:\n  input  {encode(case)}\n  python {py}\n  c++    {cpp}")
            servoing += py[-1] == "1"
            saturated += float.fromhex(py[3]) == 2.0 * case[1]["mass_kg"] * case[1]["gravity_mps2"]
        # The cases exercise both branches of the law.
        self.assertGreater(servoing, 1000)
        self.assertLess(servoing, len(cases) - 300)


if __name__ == "__main__":
    unittest.main()
