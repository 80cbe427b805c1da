# `servobench suite` tests (tests/client/suite_command_test.cc): two paper
# vehicles, 7 s of flight, one with a faster IBVS gain so that the segments
# differ. Both start off their first goal. No noise.
name: short_run
seed: 2
world: {physics_rate_hz: 1000, control_rate_hz: 100}
metrics: {settle_tolerance_px: 2, steady_state_window_s: 0.5, converged_px: 2}
targets:
  - {name: tag_a, type: square, side_m: 0.3, position_m: [1.3, 0, 1.5]}
  - {name: tag_b, type: square, side_m: 0.3, position_m: [1.3, 6, 1.5]}
mission:
  - {name: hold, duration_s: 3, goal: {distance_m: 1.3}}
  - {name: x_away_0.2m, duration_s: 4, goal: {distance_m: 1.5}}
vehicles:
  - name: uav_slow
    target: tag_a
    initial: {goal: {distance_m: 1.35, left_m: 0.04}}
    body: {mass_kg: 1.5, inertia_kgm2: [0.034, 0.046, 0.098], allow_nonphysical_inertia: true}
    rotors: {max_thrust_n: 14.715}
    controller:
      type: ibvs_mpc
      ibvs: {gain: 0.5, depth: current}
      mpc: {horizon: 10}
  - name: uav_fast
    target: tag_b
    initial: {goal: {distance_m: 1.4, up_m: 0.05}}
    body: {mass_kg: 1.5, inertia_kgm2: [0.034, 0.046, 0.080]}
    rotors: {max_thrust_n: 14.715}
    controller:
      type: ibvs_mpc
      ibvs: {gain: 1.5, depth: current}
