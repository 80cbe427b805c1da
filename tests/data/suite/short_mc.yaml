# `servobench suite` tests: a Monte Carlo of a few short trials with two
# variants. The suite drops the variants and sets the controller; variant
# `pid` merges {type: ibvs_pid}, so `servobench mc` on this file gives the
# numbers the suite must give for ibvs_mpc (variant as_written) and ibvs_pid.
name: short_mc
seed: 1
threads: 1
metrics: {settle_tolerance_px: 6, steady_state_window_s: 0.5, converged_px: 4}
targets:
  - {name: tag0, type: square, side_m: 0.3, position_m: [1.3, 0, 1.5]}
mission:
  - {name: acquire, duration_s: 3, goal: {distance_m: 1.3}}
montecarlo:
  trials: 2
  base_seed: 11
  success_px: 4
  parameters:
    - {path: "vehicles[*].body.mass_kg", distribution: uniform, relative: true, low: -0.1, high: 0.1}
    - {path: "vehicles[*].initial.goal.left_m", distribution: normal, sigma: 0.03, min: -0.1, max: 0.1}
    - {path: "vehicles[*].camera.pixel_noise_px", distribution: uniform, low: -0.2, high: 0.2}
variants:
  - name: as_written
  - name: pid
    controller: {type: ibvs_pid}
vehicles:
  - name: uav0
    initial: {goal: {distance_m: 1.3, left_m: 0}}
    body: {mass_kg: 1.5, inertia_kgm2: [0.034, 0.046, 0.098], allow_nonphysical_inertia: true}
    rotors: {max_thrust_n: 14.715}
    camera: {pixel_noise_px: 0.5}
    controller:
      type: ibvs_mpc
      ibvs: {gain: 0.5, depth: current, min_features: 3}
