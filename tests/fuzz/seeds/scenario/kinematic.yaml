# The textbook IBVS simulation: an ideal 6-DoF camera that follows the IBVS
# twist exactly (no quadrotor, no MPC). It isolates the IBVS law, Eq. (4):
# with the desired depth Z* in L_s the interaction matrix is constant, and
# the feature error decays as (1 - eta h)^k to first order (h = 0.01 s, so
# (1 - 0.005)^k, i.e. about e^(-0.5 t)). The episode test checks that decay.
# Schema: scenarios/README.md.
name: kinematic
description: >-
  Ideal kinematic camera, IBVS with desired depth and eta = 0.5: the feature
  error must decay as (1 - eta h)^k.
seed: 3
world: {physics_rate_hz: 1000, control_rate_hz: 100}
metrics: {settle_tolerance_px: 2, steady_state_window_s: 1, converged_px: 2}

targets:
  - {name: tag0, type: square, side_m: 0.3, position_m: [1.3, 0, 1.5], normal_yaw_deg: 180}

vehicles:
  - name: camera0
    target: tag0
    model: kinematic
    # Start off the goal in every translational axis and in yaw, so all six
    # twist components are excited: 0.2 m further, 0.15 m left, 0.1 m up,
    # yawed 5 degrees. Corners then lie at u in [701, 845], v in [336, 479].
    initial: {goal: {distance_m: 1.5, left_m: 0.15, up_m: 0.1, yaw_deg: 5}}
    camera: {fx_px: 700, fy_px: 700, cx_px: 640, cy_px: 360, width_px: 1280, height_px: 720}
    controller:
      ibvs: {gain: 0.5, depth: desired}
    mission:
      # e(0) ~ 150 px per feature; 150 (1 - 0.005)^k < 0.01 px after ~1920 ticks (19.2 s).
      - {name: converge, duration_s: 20, goal: {distance_m: 1.3, left_m: 0, up_m: 0, yaw_deg: 0}}
      # A second setpoint, the paper's lateral move, from rest at the first.
      - {name: y_left_0.3m, duration_s: 20, goal: {distance_m: 1.3, left_m: 0.3, up_m: 0, yaw_deg: 0}}
