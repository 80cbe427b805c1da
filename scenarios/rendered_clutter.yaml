# paper_real_rendered on a cluttered wall (docs/rendered_camera.md, "A
# textured wall"): the marker sheet hangs on a wall printed with
# scenarios/textures/clutter.png (posters, boxes, cables, a checkerboard and
# small marker-like squares; tools/make_clutter_texture.py draws it from a
# fixed seed), 2.4 x 1.8 m centred on the target. The texture moves in the
# image as the marker does and is blurred, distorted and exposed like it;
# beyond it the wall is background_level. Everything else is
# paper_real_rendered's, over its first two segments, so its metrics compare
# with that scenario's hold and x_away_0.5m. Schema: scenarios/README.md.
name: rendered_clutter
description: >-
  paper_real_rendered with the marker on a cluttered wall (a texture image),
  over its first two segments.
  Paper Sec. IV-B: the controller believes 1.73 kg, M = diag(0.04, 0.04, 0.1);
  the true inertia is 10-15% off and the true thrust 3% weaker than commanded.
  No integral action, so the thrust error leaves a visible steady-state image
  error (the paper's Fig. 4 finding). Same excitation as paper_sim.
seed: 2
threads: 0
world: {physics_rate_hz: 1000, control_rate_hz: 100, gravity_mps2: 9.81, ground: true, ground_height_m: 0}
metrics: {settle_tolerance_px: 2, steady_state_window_s: 1, converged_px: 2}

targets:
  - {name: tag0, type: square, side_m: 0.3, position_m: [1.3, 0, 1.5], normal_yaw_deg: 180}

# Same moves as paper_sim (away, left, up; target in view at every goal
# with > 100 px margin). Expected steady state (docs/architecture.md, "No integral action"): the thrust
# error turns into a vertical velocity offset, which the IBVS loop balances
# with a feature offset e = f m g (1/s - 1) / (K_vz eta Z) ~ 76 px m / Z, i.e.
# ~58 px at 1.3 m and ~42 px at 1.8 m (the vehicle sags below its goal, so
# the features sit *above* their goals, away from the bottom image edge).
mission:
  - {name: hold, duration_s: 10, goal: {distance_m: 1.3, left_m: 0, up_m: 0, yaw_deg: 0}}
  - {name: x_away_0.5m, duration_s: 25, goal: {distance_m: 1.8, left_m: 0, up_m: 0, yaw_deg: 0}}

vehicles:
  - name: uav_real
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
      # No pixel noise added to the corners: the image carries the sensor noise.
      pixel_noise_px: 0
      disparity_noise_px: 0.1          # sigma_Z = Z^2 0.1 / (700 0.12) ~ 2 mm at 1.3 m
      baseline_m: 0.12
      dropout_probability: 0
      render:
        marker: {family: aruco_4x4_50, id: 0, size_m: 0.3, border_bits: 1, quiet_zone_m: 0.06}  # > 0.05 x perimeter / sqrt(2) at the default min_marker_distance_rate (docs/rendered_camera.md)
        background_level: 0.35         # the wall beyond the printed texture
        background: {image: textures/clutter.png, size_m: [2.4, 1.8]}  # 6.25 mm per texel
        white_level: 0.85
        black_level: 0.05
        exposure_ms: 5                 # also the motion-blur window
        electrons_per_ms: 2400         # white paper ~10000 e- at 5 ms
        gain_dn_per_e: 0.02            # ~205 DN (linear) for the paper
        gamma: 2.2
        read_noise_e: 5
        shot_noise: true
        vignetting: 0.15
        blur_samples: 4
        supersampling: 16
        roi: true
        roi_margin_px: 24
        detector: {corner_refinement: subpix, corner_refinement_win_size: 5}
    estimate_noise: {velocity_mps: 0.005, attitude_deg: 0.1, body_rates_dps: 0.2, specific_force_mps2: 0.05}
    # --- what the controller believes ---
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
        terminal: riccati              # known problem 2, as in paper_sim
      model:
        # The paper's rough model (Sec. IV-B). Rotors and camera are
        # believed as they are (omitted: copied from the truth), so the
        # mismatch is exactly inertia + thrust mapping (+ drag).
        mass_kg: 1.73
        inertia_kgm2: [0.04, 0.04, 0.1]
