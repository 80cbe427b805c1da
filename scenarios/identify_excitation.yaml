# Identification flight: the paper_real vehicle (same truth:
# 1.73 kg, inertia diag(0.045, 0.044, 0.088), rotors 3% weaker than
# commanded, 30 ms rotor lag, a little drag), flown by the same controller
# with the same rough belief, through ~60 s of setpoint steps with a small
# multisine on the three torques and the total thrust. Record it with
#   servobench run scenarios/identify_excitation.yaml --log excitation.csv
# and identify it with
#   servobench identify excitation.csv --mass-kg 1.73 -o model.yaml
# Schema: scenarios/README.md (controller.excitation).
name: identify_excitation
description: >-
  The paper_real vehicle flying setpoint steps (up, away, left, back, down)
  plus a Schroeder multisine on tau_x, tau_y, tau_z and nu_z (0.3-10 Hz), so
  that the log excites the thrust scale vs offset (the total thrust varies by
  several N), the three inertias and the rotor lag. The target stays in view.
seed: 7
threads: 0
world: {physics_rate_hz: 1000, control_rate_hz: 100, gravity_mps2: 9.81, ground: true, ground_height_m: 0}
metrics: {settle_tolerance_px: 2, steady_state_window_s: 1, converged_px: 2}

targets:
  - {name: tag0, type: square, side_m: 0.3, position_m: [1.3, 0, 1.5], normal_yaw_deg: 180}

# Steps of 0.2-0.3 m (each climb or sink changes the total thrust for a
# second or two), ordered so that the target stays in view with margin:
# never closer than 1.3 m, never more than 0.3 m off its axis.
mission:
  - {name: hold, duration_s: 6, goal: {distance_m: 1.3, left_m: 0, up_m: 0, yaw_deg: 0}}
  - {name: up_0.3m, duration_s: 9, goal: {distance_m: 1.3, left_m: 0, up_m: 0.3, yaw_deg: 0}}
  - {name: away_0.3m, duration_s: 9, goal: {distance_m: 1.6, left_m: 0, up_m: 0.3, yaw_deg: 0}}
  - {name: left_0.3m, duration_s: 9, goal: {distance_m: 1.6, left_m: 0.3, up_m: 0.3, yaw_deg: 0}}
  - {name: down_0.5m, duration_s: 9, goal: {distance_m: 1.6, left_m: 0.3, up_m: -0.2, yaw_deg: 0}}
  - {name: right_0.5m, duration_s: 9, goal: {distance_m: 1.6, left_m: -0.2, up_m: -0.2, yaw_deg: 0}}
  - {name: back_home, duration_s: 9, goal: {distance_m: 1.3, left_m: 0, up_m: 0, yaw_deg: 0}}

vehicles:
  - name: uav_ident
    target: tag0
    initial: {goal: {distance_m: 1.3, left_m: 0, up_m: 0, yaw_deg: 0}}
    # --- the truth (what the world simulates) ---
    body:
      mass_kg: 1.73                    # "an approximate mass of 1.73 kg": taken as exact
      # 10-15% off the believed diag(0.04, 0.04, 0.1): +12.5%, +10%, -12%.
      # Unlike the paper's numbers this inertia is physical
      # (0.088 <= 0.045 + 0.044), so no allow_nonphysical_inertia.
      inertia_kgm2: [0.045, 0.044, 0.088]
      linear_drag_ns_per_m: 0.1        # a little air drag the controller does not model
    rotors:
      layout: x
      arm_length_m: 0.25
      yaw_moment_per_thrust_m: 0.016
      time_constant_s: 0.03            # a slightly slower motor than the ideal one
      min_thrust_n: 0
      max_thrust_n: 17.0               # ~4 g m in total, as in (8)
      # The paper's force-to-thrust error: every rotor delivers 3% less
      # than commanded. Each 1% gives roughly 20 px at 1.3 m.
      thrust_scale: 0.97
      thrust_offset_n: 0
    camera:
      # ZED-like stereo camera: 1280 x 720, fx = fy = 700 px, 0.12 m baseline.
      fx_px: 700
      fy_px: 700
      cx_px: 640
      cy_px: 360
      width_px: 1280
      height_px: 720
      rate_hz: 100
      latency_ms: 0
      # Mild sensor noise; the thrust error, not the noise, sets the
      # steady-state error (tens of px against a fraction of a px).
      pixel_noise_px: 0.3
      disparity_noise_px: 0.1          # sigma_Z = Z^2 0.1 / (700 0.12) ~ 2 mm at 1.3 m
      baseline_m: 0.12
      dropout_probability: 0
    estimate_noise: {velocity_mps: 0.005, attitude_deg: 0.1, body_rates_dps: 0.2, specific_force_mps2: 0.05}
    # --- what the controller believes ---
    controller:
      type: ibvs_mpc
      # The identification input: added to the commanded wrench and recorded in the log.
      excitation:
        torque_rms_nm: [0.03, 0.03, 0.01]   # ~0.7 rad/s^2 RMS roll/pitch, 0.1 yaw
        thrust_rms_n: 1.5                   # total thrust; ~0.9 m/s^2 RMS vertical
        min_frequency_hz: 0.3
        max_frequency_hz: 10                # above the 5 Hz corner of the 30 ms rotor lag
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
        terminal: riccati              # known problem 2, as in paper_sim
      model:
        # The paper's rough model (Sec. IV-B). Rotors and camera are
        # believed as they are (omitted: copied from the truth), so the
        # mismatch is exactly inertia + thrust mapping (+ drag).
        mass_kg: 1.73
        inertia_kgm2: [0.04, 0.04, 0.1]
