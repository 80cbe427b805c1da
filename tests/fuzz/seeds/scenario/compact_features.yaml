# Many schema features in few bytes: two targets (square, points), a PID and
# an MPC vehicle, inline believed model, replicate, per-vehicle mission.
name: compact
seed: 18446744073709551615
threads: 1
world: {physics_rate_hz: 500, control_rate_hz: 100, gravity_mps2: 9.81, ground: true, ground_height_m: 0}
metrics: {settle_tolerance_px: 3, steady_state_window_s: 0.5, converged_px: 3}
targets:
  - {name: sq, side_m: 0.3, position_m: [1.3, 0, 1.5], normal_yaw_deg: 180}
  - {name: pts, type: points, points_m: [[0.1, 0.1, 0], [-0.1, 0.1, 0], [-0.1, -0.1, 0], [0.1, -0.12, 0]], position_m: [0, 5, 1.5]}
mission:
  - {name: hold, duration_s: 1}
vehicles:
  - name: a
    target: sq
    body: {mass_kg: 1.5, inertia_kgm2: [0.034, 0.046, 0.098], allow_nonphysical_inertia: true}
    rotors: {layout: x, arm_length_m: 0.25, max_thrust_n: 12}
    camera: {fx_px: 700, fy_px: 700, cx_px: 640, cy_px: 360, width_px: 1280, height_px: 720, latency_ms: 10, pixel_noise_px: 0.5}
    estimate_noise: {velocity_mps: 0.01, attitude_deg: 0.1}
    controller:
      type: ibvs_mpc
      ibvs: {gain: 0.5, depth: mean}
      mpc: {horizon: 10, terminal: soft, fallback: shifted_plan, tilt_limit_deg: 20}
      model: {mass_kg: 1.6, inertia_kgm2: [0.04, 0.04, 0.1]}
    initial: {goal: {distance_m: 1.5, left_m: 0.1}}
  - name: b
    target: 1
    controller: {type: ibvs_pid}
    replicate: {count: [2, 1, 1], spacing_m: [3, 0, 0]}
    mission:
      - {duration_s: 0.5, goal: {distance_m: 1.0, up_m: 0.1, yaw_deg: 10}}
