# 100 quadrotors, each with its own target and its own IBVS-MPC, in one
# world (scale). One vehicle entry with `replicate` stands for a
# 10 x 10 grid of (vehicle, own target) pairs 4 m apart in world x and y:
# instance (i, j) is the template shifted by (4 i, 4 j, 0) m, named
# uav_<k> / tag_<k> with k = 10 i + j (00..99). Each vehicle hovers 1.3 m
# in front of its target; the next vehicle along x stands 2.7 m beyond that
# target, and no move (0.5 m) brings two vehicles within 3 m of each other
# (frames are 0.4 m wide), so they do not interact. Schema: scenarios/README.md.
name: swarm_100
description: >-
  100 paper_sim vehicles on a 10 x 10 grid, 4 m apart, each servoing on its
  own target through the paper's away / left / up moves.
seed: 5
threads: 0                             # perception + control on all cores; results do not depend on it
world: {physics_rate_hz: 1000, control_rate_hz: 100}
metrics: {settle_tolerance_px: 2, steady_state_window_s: 1, converged_px: 2}

targets:
  - {name: tag, type: square, side_m: 0.3, position_m: [1.3, 0, 1.5], normal_yaw_deg: 180}

mission:
  - {name: hold, duration_s: 5, goal: {distance_m: 1.3}}
  - {name: x_away_0.5m, duration_s: 20, goal: {distance_m: 1.8}}
  - {name: y_left_0.5m, duration_s: 20, goal: {distance_m: 1.8, left_m: 0.5}}
  - {name: z_up_0.5m, duration_s: 20, goal: {distance_m: 1.8, left_m: 0.5, up_m: 0.5}}

vehicles:
  - name: uav
    target: tag                        # each instance gets its own shifted copy of this target
    replicate: {count: [10, 10, 1], spacing_m: [4, 4, 0]}
    body: {mass_kg: 1.5, inertia_kgm2: [0.034, 0.046, 0.098], allow_nonphysical_inertia: true}
    rotors: {arm_length_m: 0.25, max_thrust_n: 14.715}
    controller:
      type: ibvs_mpc
      ibvs: {gain: 0.5, depth: current}
      mpc: {horizon: 10, terminal: riccati}
