# Identification flight of the Iris-type asymmetric frame with Gazebo's
# motor model (PX4 SITL): thrust through rotor speed squared, speed lagging
# the command 12.5 ms up and 25 ms down. Setpoint steps plus a multisine on
# the torques and the total thrust, with paper_real's sensor noise. Record
# it and identify it from the log alone (the mass given; iris_geometry.yaml
# holds the `rotors:` list and yaw_moment_per_thrust_m of this file):
#   servobench run scenarios/identify_gazebo_iris.yaml --log iris.csv
#   servobench identify iris.csv --mass-kg 1.5 --geometry iris_geometry.yaml --motor-lag speed -o model.yaml
# then fly scenarios/iris_gazebo_real.yaml with `controller.model: model.yaml`
# (docs/identification.md; the ctest server_gazebo_iris_identification_test
# runs the whole pipeline).
# Schema: scenarios/README.md.
name: identify_gazebo_iris
description: >-
  Iris-type frame (PX4 Gazebo SITL geometry, c = 0.05 m) with the Gazebo
  motor model, flying setpoint steps plus a 0.3-10 Hz multisine on tau and
  nu_z, under a rough linear thrust belief; the log identifies inertia, the
  thrust curve and the two rotor time constants.
seed: 11
threads: 0
world: {physics_rate_hz: 1000, control_rate_hz: 100, gravity_mps2: 9.81, ground: true, ground_height_m: 0}
metrics: {settle_tolerance_px: 2, steady_state_window_s: 1, converged_px: 2}

targets:
  - {name: tag0, type: square, side_m: 0.3, position_m: [1.3, 0, 1.5], normal_yaw_deg: 180}

mission:
  - {name: hold, duration_s: 6, goal: {distance_m: 1.3, left_m: 0, up_m: 0, yaw_deg: 0}}
  - {name: up_0.3m, duration_s: 9, goal: {distance_m: 1.3, left_m: 0, up_m: 0.3, yaw_deg: 0}}
  - {name: away_0.3m, duration_s: 9, goal: {distance_m: 1.6, left_m: 0, up_m: 0.3, yaw_deg: 0}}
  - {name: left_0.3m, duration_s: 9, goal: {distance_m: 1.6, left_m: 0.3, up_m: 0.3, yaw_deg: 0}}
  - {name: down_0.5m, duration_s: 9, goal: {distance_m: 1.6, left_m: 0.3, up_m: -0.2, yaw_deg: 0}}
  - {name: right_0.5m, duration_s: 9, goal: {distance_m: 1.6, left_m: -0.2, up_m: -0.2, yaw_deg: 0}}
  - {name: back_home, duration_s: 9, goal: {distance_m: 1.3, left_m: 0, up_m: 0, yaw_deg: 0}}

vehicles:
  - name: iris_ident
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
      excitation:
        torque_rms_nm: [0.02, 0.02, 0.02]
        thrust_rms_n: 1.0
        min_frequency_hz: 0.3
        max_frequency_hz: 10
        components: 8
        start_s: 1
        end_s: 59
        ramp_s: 1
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
