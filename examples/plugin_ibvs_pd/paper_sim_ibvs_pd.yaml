# scenarios/paper_sim.yaml flown by the example plugin's controller type
# ibvs_pd (README.md beside this file) instead of the paper's IBVS-MPC:
# everything but the controller section is paper_sim's.
#   servobench run --plugin build/examples/plugin_ibvs_pd/libservobench_ibvs_pd.so \
#     examples/plugin_ibvs_pd/paper_sim_ibvs_pd.yaml
name: paper_sim_ibvs_pd
description: >-
  Paper Sec. IV-A vehicle and mission (1.5 kg, target 1.3 m ahead, then 0.5 m
  along x, y, z by changing s*), flown by ibvs_pd: IBVS velocity law, P
  velocity loop, PD attitude, no MPC.
seed: 1
threads: 0
world: {physics_rate_hz: 1000, control_rate_hz: 100, gravity_mps2: 9.81, ground: true, ground_height_m: 0}
metrics: {settle_tolerance_px: 2, steady_state_window_s: 1, converged_px: 2}

targets:
  # "4 coplanar non-collinear points": a 0.3 m square, 1.5 m up, facing -x
  # (the vehicle looks along +x at it).
  - {name: tag0, type: square, side_m: 0.3, position_m: [1.3, 0, 1.5], normal_yaw_deg: 180}

# The excitation of Sec. IV: 0.5 m along x, y and z, one after the other.
# Order and sign keep the target in view (docs/architecture.md, "Mission geometry"):
# first move *away* (1.3 -> 1.8 m, so the marker shrinks from ~160 px to
# ~117 px across), then left and up from there. Target corners at each goal
# with fx = 700 px, 1280 x 720 (centre 640, 360):
#   hold  1.3 m          u in [559, 721], v in [279, 441]
#   away  1.8 m          u in [582, 698], v in [302, 418]
#   left  1.8 m, 0.5 l   u in [776, 892], v in [302, 418]   (target to the right)
#   up    1.8 m, 0.5 l, 0.5 u   u in [776, 892], v in [496, 612]   (target below)
# so > 100 px of margin at every goal (tests/server/scenario_test.cc checks it).
# Durations: the feature error decays about as e^(-eta t) with eta = 0.5;
# a 0.5 m lateral move seen from 1.8 m starts near 195 px per feature, and
# 195 e^(-0.5 t) < 0.5 px needs t > 12 s, plus ~0.3 s of MPC lag and the
# transient of known problem 5 (the tilt first moves the features): 25 s
# per move leaves several seconds of margin for steady_state_px < 0.5.
mission:
  - {name: hold, duration_s: 5, goal: {distance_m: 1.3, left_m: 0, up_m: 0, yaw_deg: 0}}
  - {name: x_away_0.5m, duration_s: 25, goal: {distance_m: 1.8, left_m: 0, up_m: 0, yaw_deg: 0}}
  - {name: y_left_0.5m, duration_s: 25, goal: {distance_m: 1.8, left_m: 0.5, up_m: 0, yaw_deg: 0}}
  - {name: z_up_0.5m, duration_s: 25, goal: {distance_m: 1.8, left_m: 0.5, up_m: 0.5, yaw_deg: 0}}

vehicles:
  - name: uav0
    target: tag0
    model: quadrotor
    # "starts at an approximate distance to the target of 1.3 m": hovering
    # at the first goal, so `hold` checks that a converged loop stays put.
    initial: {goal: {distance_m: 1.3, left_m: 0, up_m: 0, yaw_deg: 0}}
    body:
      mass_kg: 1.5
      # The paper's inertia verbatim. 0.098 > 0.034 + 0.046 breaks the
      # triangle inequality no rigid body can break (physics/vehicle.h);
      # Bullet integrates it anyway, and reproducing the paper wins here.
      inertia_kgm2: [0.034, 0.046, 0.098]
      allow_nonphysical_inertia: true
      linear_drag_ns_per_m: 0          # no disturbance
    rotors:
      layout: x
      arm_length_m: 0.25               # a_l, not given by the paper (docs/architecture.md)
      yaw_moment_per_thrust_m: 0.016
      time_constant_s: 0.02
      min_thrust_n: 0
      # (8): 0 <= nu_z <= 4 g m, i.e. m g = 14.715 N per rotor.
      max_thrust_n: 14.715
      thrust_scale: 1.0                # exact force-to-thrust mapping
      thrust_offset_n: 0
    camera:
      # ZED-like (docs/architecture.md): the paper gives no camera.
      fx_px: 700
      fy_px: 700
      cx_px: 640
      cy_px: 360
      width_px: 1280
      height_px: 720
      distortion: [0, 0, 0, 0, 0]
      mount: {rpy_deg: [0, 0, 0], position_m: [0, 0, 0]}   # forward-looking, at the body origin
      rate_hz: 100
      latency_ms: 0
      pixel_noise_px: 0
      disparity_noise_px: 0
      baseline_m: 0.12
      dropout_probability: 0
    estimate_noise: {velocity_mps: 0, attitude_deg: 0, body_rates_dps: 0, specific_force_mps2: 0}
    controller:
      type: ibvs_pd
      # The defaults, spelled out (README.md beside this file).
      params:
        gain: 0.5                      # IBVS eta (1/s), as paper_sim's ibvs.gain
        kv: 2                          # velocity loop (1/s)
        kp_att: [100, 100, 16]         # attitude P (1/s^2): roll, pitch, yaw
        kd_att: [16, 16, 8]            # attitude D (1/s)
        max_tilt_deg: 20
        max_speed_mps: 1
