# 1000 quadrotors, each with its own target and its own IBVS-MPC (scale).
# One vehicle entry with `replicate` stands for a 40 x 25 grid of (vehicle,
# own target) pairs 4 m apart in world x and y: instance (i, j) is the
# template shifted by (4 i, 4 j, 0) m, named uav_<k> / tag_<k> with
# k = 25 i + j (000..999). As in swarm_100, no move brings two vehicles
# within 3 m of each other, so the world keeps its cells of 16 vehicles
# (physics/world.h) and steps them on all workers. The mission is short
# (10 s): a run keeps every vehicle's time series, about 0.5 KB per vehicle
# per tick, so this one needs about 0.6 GB. Schema: scenarios/README.md.
name: swarm_1000
description: >-
  1000 paper_sim vehicles on a 40 x 25 grid, 4 m apart, each servoing on its
  own target through a hold and the paper's away move.
seed: 5
threads: 0                             # perception, control and physics cells on all cores; results do not depend on it
world: {physics_rate_hz: 1000, control_rate_hz: 100}
metrics: {settle_tolerance_px: 2, steady_state_window_s: 1, converged_px: 2}

targets:
  - {name: tag, type: square, side_m: 0.3, position_m: [1.3, 0, 1.5], normal_yaw_deg: 180}

mission:
  - {name: hold, duration_s: 2, goal: {distance_m: 1.3}}
  - {name: x_away_0.5m, duration_s: 8, goal: {distance_m: 1.8}}

vehicles:
  - name: uav
    target: tag                        # each instance gets its own shifted copy of this target
    replicate: {count: [40, 25, 1], spacing_m: [4, 4, 0]}
    body: {mass_kg: 1.5, inertia_kgm2: [0.034, 0.046, 0.098], allow_nonphysical_inertia: true}
    rotors: {arm_length_m: 0.25, max_thrust_n: 14.715}
    controller:
      type: ibvs_mpc
      ibvs: {gain: 0.5, depth: current}
      mpc: {horizon: 10, terminal: riccati}
