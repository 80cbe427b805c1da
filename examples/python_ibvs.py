#!/usr/bin/env python3
"""The example controller ``ibvs_pd`` in Python, flying paper_sim through a server.

The law is examples/plugin_ibvs_pd/ibvs_pd_law.h (the C++ plugin of the same
controller type) written again in plain Python floats, operation for
operation in the same order, so the commands it sends are bit-identical to
the plugin's for the same observation (Python floats never fuse a multiply
and an add; math.sqrt/sin/cos/atan2 are the C library's, math.remainder is
IEEE 754's):

  features -> IBVS camera twist v_c = -gain (L^T L)^-1 L^T (s - s*)
           -> world velocity reference v_ref = R_WB R_BC v_c[0:3], norm <= max_speed
           -> P velocity loop: f = kv (v_ref - v_W) + [0, 0, g] -> thrust, roll*, pitch*
           -> PD attitude loop -> torques;  command [tau_x, tau_y, tau_z, thrust] (wrench)

The script takes scenarios/paper_sim.yaml, switches its vehicle to
``controller: {type: remote, command: wrench}``, submits it to a running
servobench-server and drives the vehicle in lockstep (one observe, one
command per control tick). It prints the metrics and exits 0 only when every
vehicle converged (1 otherwise, 2 on a usage or connection error)::

    build/server/apps/servobench-server --listen 127.0.0.1:7878 &
    PYTHONPATH=client/python python3 examples/python_ibvs.py --server 127.0.0.1:7878
"""

import argparse
import json
import math
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "client", "python"))  # the package from the source tree

import servobench  # noqa: E402

MIN_POINTS = 4                   # ibvs_pd::kMinPoints
PIVOT_TOLERANCE = 1e-12          # ibvs_pd::kPivotTolerance
TWO_PI = 6.283185307179586       # ibvs_pd::kTwoPi (math.tau)
DEG_TO_RAD = 0.017453292519943295  # ibvs_pd::kDegToRad


def _clamp(v, lo, hi):
    # ibvs_pd::Clamp (a NaN passes through).
    if v < lo:
        return lo
    if v > hi:
        return hi
    return v


def _usable(p):
    x, y, z, xg, yg, valid = p
    return (valid and math.isfinite(x) and math.isfinite(y) and math.isfinite(xg) and math.isfinite(yg)
            and math.isfinite(z) and z > 0.0)


def solve_ibvs(points, gain):
    """Step 2: v_c (6 floats) from the usable points, or None when singular.
    points: (x, y, Z, x*, y*, valid) tuples."""
    M = [[0.0] * 7 for _ in range(6)]
    for p in points:
        if not _usable(p):
            continue
        x, y, depth, xg, yg, _ = p
        iz = 1.0 / depth
        ex = x - xg
        ey = y - yg
        r0 = (-iz, 0.0, x * iz, x * y, -(1.0 + x * x), y)
        r1 = (0.0, -iz, y * iz, 1.0 + y * y, -(x * y), -x)
        for r, e in ((r0, ex), (r1, ey)):
            for j in range(6):
                Mj = M[j]
                rj = r[j]
                for k in range(6):
                    Mj[k] = Mj[k] + rj * r[k]
            for j in range(6):
                M[j][6] = M[j][6] + r[j] * e
    scale = 0.0
    for j in range(6):
        for k in range(6):
            scale = abs(M[j][k]) if abs(M[j][k]) > scale else scale
    if not (scale > 0.0):
        return None
    for c in range(6):
        p = c
        for r in range(c + 1, 6):
            if abs(M[r][c]) > abs(M[p][c]):
                p = r
        if not (abs(M[p][c]) > PIVOT_TOLERANCE * scale):
            return None
        if p != c:
            M[c], M[p] = M[p], M[c]
        Mc = M[c]
        for r in range(c + 1, 6):
            Mr = M[r]
            f = Mr[c] / Mc[c]
            for k in range(c, 7):
                Mr[k] = Mr[k] - f * Mc[k]
    u = [0.0] * 6
    for r in range(5, -1, -1):
        t = M[r][6]
        for k in range(r + 1, 6):
            t = t - M[r][k] * u[k]
        u[r] = t / M[r][r]
    return [-gain * u[j] for j in range(6)]


def rotation_from_quaternion(q):
    """R_WB of a unit quaternion (w, x, y, z), not renormalised (step 3)."""
    w, x, y, z = q
    return [[1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - w * z), 2.0 * (x * z + w * y)],
            [2.0 * (x * y + w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - w * x)],
            [2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y)]]


def rotate(m, v):
    return [m[i][0] * v[0] + m[i][1] * v[1] + m[i][2] * v[2] for i in range(3)]


def ibvs_pd_step(gains, vehicle, points, state):
    """One control tick (steps 1-6 of ibvs_pd_law.h): (wrench, v_c, v_ref, num_used, servoing).

    gains: dict gain, kv, kp_att[3], kd_att[3], max_tilt_rad, max_speed_mps;
    vehicle: dict mass_kg, inertia_kgm2[3], gravity_mps2, R_BC (rows);
    points: (x, y, Z, x*, y*, valid) per target point;
    state: dict v_W_mps, q_WB (w, x, y, z), rpy_rad, omega_B_radps, goal_yaw_rad."""
    # 1-2. Features -> v_c.
    num_used = sum(1 for p in points if _usable(p))
    v_c = solve_ibvs(points, gains["gain"]) if num_used >= MIN_POINTS else None
    servoing = v_c is not None
    if not servoing:
        v_c = [0.0] * 6

    # 3. v_ref in W.
    R = rotation_from_quaternion(state["q_WB"])
    v_B = rotate(vehicle["R_BC"], v_c)
    v_ref = rotate(R, v_B)
    n = math.sqrt(v_ref[0] * v_ref[0] + v_ref[1] * v_ref[1] + v_ref[2] * v_ref[2])
    if n > gains["max_speed_mps"]:
        k = gains["max_speed_mps"] / n
        v_ref = [v_ref[i] * k for i in range(3)]

    # 4. Specific force and thrust.
    m = vehicle["mass_kg"]
    g = vehicle["gravity_mps2"]
    v_W = state["v_W_mps"]
    f = [gains["kv"] * (v_ref[i] - v_W[i]) for i in range(3)]
    f[2] = f[2] + g
    thrust = _clamp(m * (f[0] * R[0][2] + f[1] * R[1][2] + f[2] * R[2][2]), 0.0, 2.0 * m * g)

    # 5. Attitude reference in the heading frame of the current yaw.
    rpy = state["rpy_rad"]
    cp = math.cos(rpy[2])
    sp = math.sin(rpy[2])
    fx = cp * f[0] + sp * f[1]
    fy = -sp * f[0] + cp * f[1]
    tilt = gains["max_tilt_rad"]
    att_ref = (_clamp(math.atan2(-fy, math.sqrt(fx * fx + f[2] * f[2])), -tilt, tilt),
               _clamp(math.atan2(fx, f[2]), -tilt, tilt),
               state["goal_yaw_rad"])

    # 6. PD attitude.
    J, kp, kd, omega = vehicle["inertia_kgm2"], gains["kp_att"], gains["kd_att"], state["omega_B_radps"]
    wrench = []
    for i in range(3):
        e = math.remainder(att_ref[i] - rpy[i], TWO_PI)
        wrench.append(J[i] * (kp[i] * e - kd[i] * omega[i]))
    wrench.append(thrust)
    return wrench, v_c, v_ref, num_used, servoing


class IbvsPd(servobench.RemoteController):
    """The ``ibvs_pd`` controller type as a remote controller (its params, same defaults)."""

    command = "wrench"

    def __init__(self, gain=0.5, kv=2.0, kp_att=(100.0, 100.0, 16.0), kd_att=(16.0, 16.0, 8.0),
                 max_tilt_deg=20.0, max_speed_mps=1.0):
        self.gains = {"gain": float(gain), "kv": float(kv), "kp_att": [float(v) for v in kp_att],
                      "kd_att": [float(v) for v in kd_att], "max_tilt_rad": float(max_tilt_deg) * DEG_TO_RAD,
                      "max_speed_mps": float(max_speed_mps)}
        self.vehicle = None

    def reset(self, setup):
        self.vehicle = {"mass_kg": setup.mass_kg, "inertia_kgm2": list(setup.inertia_kgm2),
                        "gravity_mps2": setup.gravity_mps2, "R_BC": [list(r) for r in setup.R_BC]}

    def step(self, obs):
        points = [(f.normalized[0], f.normalized[1], f.depth_m, g.normalized[0], g.normalized[1], f.valid)
                  for f, g in zip(obs.features, obs.desired)]
        state = {"v_W_mps": obs.v_W_mps, "q_WB": obs.q_WB, "rpy_rad": obs.rpy_rad,
                 "omega_B_radps": obs.omega_B_radps, "goal_yaw_rad": obs.goal_yaw_rad}
        return ibvs_pd_step(self.gains, self.vehicle, points, state)[0]


def _fmt(x, spec):
    return format(x, spec) if isinstance(x, (int, float)) and not isinstance(x, bool) else "-"


def print_metrics(m):
    print(f"scenario {m.get('scenario')}  seed {m.get('seed')}  sim {_fmt(m.get('sim_time_s'), '.2f')} s  "
          f"wall {_fmt(m.get('wall_time_s'), '.2f')} s")
    print(f"{'vehicle':<10} {'segment':<14} {'status':<14} {'settle s':>9} {'steady px':>10} {'rms px':>9} "
          f"{'tilt deg':>9}")
    for v in m.get("vehicles", []):
        for s in v.get("segments", []):
            print(f"{v.get('name', ''):<10} {s.get('name', ''):<14} {s.get('status', ''):<14} "
                  f"{_fmt(s.get('settle_time_s'), '9.2f'):>9} {_fmt(s.get('steady_state_px'), '10.3f'):>10} "
                  f"{_fmt(s.get('feature_rms_px'), '9.2f'):>9} {_fmt(s.get('max_tilt_deg'), '9.2f'):>9}")
        reason = f" ({v['reason']})" if v.get("reason") else ""
        print(f"{v.get('name', ''):<10} {'(vehicle)':<14} {v.get('status', '')}{reason}")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--server", default="127.0.0.1:7878", help="HOST:PORT of servobench-server")
    ap.add_argument("--token-file", help="file whose first line is the server's token")
    ap.add_argument("--scenario", default=os.path.join(HERE, "..", "scenarios", "paper_sim.yaml"),
                    help="scenario whose vehicles get the remote wrench controller (default: paper_sim)")
    ap.add_argument("--seed", type=int, help="override the scenario's seed")
    ap.add_argument("--json", help="write the metrics JSON here")
    args = ap.parse_args(argv)

    host, _, port = args.server.rpartition(":")
    if not host or not port.isdigit():
        print(f"error: --server {args.server}: expected HOST:PORT", file=sys.stderr)
        return 2
    token = None
    if args.token_file:
        with open(args.token_file, encoding="utf-8") as f:
            token = f.readline().rstrip("\r\n")
    with open(args.scenario, encoding="utf-8") as f:
        scenario = servobench.with_remote_controller(f.read(), command="wrench")

    try:
        with servobench.Client(host, int(port), token=token) as client:
            last = [-1]

            def progress(p):
                decile = int(10 * p.fraction)
                if decile > last[0]:
                    last[0] = decile
                    print(f"  progress {100 * p.fraction:3.0f}%", file=sys.stderr, flush=True)
            metrics = client.fly(scenario, IbvsPd, seed=args.seed, on_progress=progress)
    except servobench.ServobenchError as e:
        print(f"error: {e.message} ({e.code})", file=sys.stderr)
        return 2
    print_metrics(metrics)
    if args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump(metrics, f, indent=2)
            f.write("\n")
    converged = all(v.get("status") == "converged" for v in metrics.get("vehicles", [])) and metrics.get("vehicles")
    print("converged" if converged else "NOT converged")
    return 0 if converged else 1


if __name__ == "__main__":
    sys.exit(main())
