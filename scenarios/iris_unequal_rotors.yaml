# iris_asymmetric with rotors that differ from one another, as PX4 logs them
# per rotor (CA_ROTOR{i}_KM) and as mismatched propellers and a tired motor
# make them: rotor 2 (front-left) has a 20% larger yaw moment coefficient
# and rotor 3 (rear-right) a 20% smaller one, and rotor 2's motor tops out at
# 6.4 N instead of 7.07 N. The per-rotor keys of `rotors.list[j]` reach the
# physics (each rotor's yaw reaction and clamp), the mixer (allocation and
# limits) and the MPC's bounds (k_x, k_y from the allocation with these c_j;
# nu_max = min_j f_max,j / h_j). Schema: scenarios/README.md.
name: iris_unequal_rotors
description: >-
  paper_sim's mission (hold, then 0.5 m away, left and up) with an Iris-type
  frame: 1.5 kg, M = diag(0.029, 0.029, 0.055), rotors at x = +-0.13 m,
  y = +-0.22 m (front) and +-0.20 m (rear), c = 0.05 m but 0.06 m on rotor 2
  and 0.04 m on rotor 3, 7.07 N per rotor but 6.4 N on rotor 2.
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
      inertia_kgm2: [0.029125, 0.029125, 0.055225]   # Gazebo's iris.sdf
      linear_drag_ns_per_m: 0
    rotors:
      # PX4's rotor order for a quad X: front-right, rear-left, front-left,
      # rear-right; the front pair sits wider apart than the rear one.
      list:
        - {position_m: [0.13, -0.22, 0.023], spin: ccw}
        - {position_m: [-0.13, 0.20, 0.023], spin: ccw}
        - {position_m: [0.13, 0.22, 0.023], spin: cw, yaw_moment_per_thrust_m: 0.06, max_thrust_n: 6.4}
        - {position_m: [-0.13, -0.20, 0.023], spin: cw, yaw_moment_per_thrust_m: 0.04}
      yaw_moment_per_thrust_m: 0.05
      time_constant_s: 0.02
      min_thrust_n: 0
      # Gazebo's iris: 5.84e-6 N/(rad/s)^2 x (1100 rad/s)^2 = 7.07 N per rotor.
      max_thrust_n: 7.07
      thrust_scale: 1.0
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
      type: ibvs_mpc
      ibvs: {gain: 0.5, depth: current, min_features: 4}
      # Known problem 3: (19) asks for body rates, (18) for zero attitude;
      # zero rates keep the reference consistent.
      reference: {lever_arm: false, body_rates: zero, max_speed_mps: 0}
      mpc:
        horizon: 10
        # Paper: Q_x eigenvalues in [1, 100], Q_u in [1, 2]: velocity 100,
        # attitude and rates 1; torques 2, thrust 1.
        q_x: [100, 100, 100, 1, 1, 1, 1, 1, 1]
        q_u: [2, 2, 2, 1]
        tilt_limit_deg: 20             # pi/9
        yaw_limit_deg: 20
        min_thrust_n: 0
        yaw_torque_limit_nm: 0.2
        # Known problem 2: the paper's terminal equality (29) is infeasible
        # for all but tiny velocity errors with N = 10, h = 0.01 s. The
        # cost-only DARE terminal Q_f (26) is what flies; `equality` is
        # there to compare (see the README), with the fallback below.
        terminal: riccati
        max_iterations: 2000
        warm_start: true
        fallback: terminal_cost
      # mpc.arm_length_m omitted: the roll/pitch torque bounds come from the
      # listed geometry and its per-rotor c_j (docs/architecture.md, "Rotor
      # geometry"), and max_thrust_to_weight from the rotors' own limits
      # (min_j f_max,j / h_j: rotor 2's 6.4 N binds).
      # model: omitted -> the controller believes the truth above.
