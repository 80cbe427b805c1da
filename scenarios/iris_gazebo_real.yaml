# paper_real's experiment with the Iris-type frame and Gazebo's motor model
# (scenarios/identify_gazebo_iris.yaml has the same vehicle): paper_sim's
# mission under a rough belief, whose linear thrust map gives 3% too little
# thrust at hover, so the MPC (no integral action) holds a steady-state
# image error. Flying it again with the model identified from
# identify_gazebo_iris's log removes it (docs/identification.md).
# Schema: scenarios/README.md.
name: iris_gazebo_real
description: >-
  paper_sim's mission (hold, then 0.5 m away, left and up) with the Iris-type
  frame and the Gazebo motor model, under a rough belief (linear thrust map
  3% weak at hover, inertia 10-15% off).
seed: 2
threads: 0
world: {physics_rate_hz: 1000, control_rate_hz: 100, gravity_mps2: 9.81, ground: true, ground_height_m: 0}
metrics: {settle_tolerance_px: 2, steady_state_window_s: 1, converged_px: 2}

targets:
  - {name: tag0, type: square, side_m: 0.3, position_m: [1.3, 0, 1.5], normal_yaw_deg: 180}

mission:
  - {name: hold, duration_s: 10, goal: {distance_m: 1.3, left_m: 0, up_m: 0, yaw_deg: 0}}
  - {name: x_away_0.5m, duration_s: 25, goal: {distance_m: 1.8, left_m: 0, up_m: 0, yaw_deg: 0}}
  - {name: y_left_0.5m, duration_s: 25, goal: {distance_m: 1.8, left_m: 0.5, up_m: 0, yaw_deg: 0}}
  - {name: z_up_0.5m, duration_s: 25, goal: {distance_m: 1.8, left_m: 0.5, up_m: 0.5, yaw_deg: 0}}

vehicles:
  - name: iris
    target: tag0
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
        - {position_m: [0.13, 0.22, 0.023], spin: cw}
        - {position_m: [-0.13, -0.20, 0.023], spin: cw}
      yaw_moment_per_thrust_m: 0.05
      min_thrust_n: 0
      # Gazebo's motor model (gazebo_motor_model.cpp with iris.sdf): rotor
      # speed w = 100 + 1000 x rad/s for the command x = cmd / max_thrust_n
      # in [0, 1], thrust 5.84e-6 w^2 (7.07 N at 1100 rad/s), speed lag
      # 1/80 s up and 1/40 s down. With s0 = 100/1100 = 1/11 the curve is
      # [s0^2, 2 s0 (1 - s0), (1 - s0)^2] = [1/121, 20/121, 100/121].
      max_thrust_n: 7.07
      thrust_curve: [0.008264462809917356, 0.1652892561983471, 0.8264462809917356]
      lag: speed
      time_constant_up_s: 0.0125
      time_constant_down_s: 0.025
      thrust_scale: 1.0
      thrust_offset_n: 0
    camera:
      fx_px: 700
      fy_px: 700
      cx_px: 640
      cy_px: 360
      width_px: 1280
      height_px: 720
      rate_hz: 100
      latency_ms: 0
      pixel_noise_px: 0.3
      disparity_noise_px: 0.1
      baseline_m: 0.12
      dropout_probability: 0
    # The estimator noise of paper_real (a real vehicle's log is noisy).
    estimate_noise: {velocity_mps: 0.005, attitude_deg: 0.1, body_rates_dps: 0.2, specific_force_mps2: 0.05}
    controller:
      type: ibvs_mpc
      ibvs: {gain: 0.5, depth: current}
      reference: {body_rates: zero}
      mpc:
        horizon: 10
        q_x: [100, 100, 100, 1, 1, 1, 1, 1, 1]
        q_u: [2, 2, 2, 1]
        tilt_limit_deg: 20
        yaw_limit_deg: 20
        terminal: riccati
      model:
        # A rough belief: a linear thrust map from a bench test (tangent of
        # the true curve, but 0.11 N per rotor optimistic: 3% too little
        # thrust at hover), and the inertia 10-15% off.
        mass_kg: 1.5
        inertia_kgm2: [0.025, 0.033, 0.06]
        rotors: {thrust_scale: 1.312, thrust_offset_n: -2.64}
