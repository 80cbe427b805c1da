# A close approach that the paper's cascade cannot fly without losing the
# target, next to the LTV MPC with the image dynamics and the field-of-view
# constraint inside (docs/ltv_mpc.md). Both vehicles fly the same mission with
# the same IBVS gain, each with its own target, 6 m apart.
#
# From 1.0 m in front of the 0.3 m square, the goal is 0.35 m from it and
# 0.05 m to the left: the target then fills most of the 720 px image height,
# and the forward pitch the cascade commands to start the approach moves the
# features up by a further ~700 tan(pitch) px. With eta = 1.5 the paper's
# IBVS-MPC pushes corners out of the image, holds hover without them and never
# sees them again (status lost_target); ibvs_ltv_mpc keeps every feature in
# view (features_lost_steps 0, fov_active_steps > 0: its image bounds were
# active on those ticks) and converges. The outcome is sensitive to the goal
# and the gain: docs/ltv_mpc.md lists the neighbouring settings measured.
name: ltv_fov
description: >-
  Close fast approach (1.0 m -> 0.35 m, 0.05 m left, eta 1.5): the paper's
  IBVS-MPC loses the target (lost_target), ibvs_ltv_mpc keeps every feature
  in view with its field-of-view constraint and converges.
seed: 1
threads: 0
world: {physics_rate_hz: 1000, control_rate_hz: 100, gravity_mps2: 9.81, ground: true, ground_height_m: 0}
metrics: {settle_tolerance_px: 2, steady_state_window_s: 1, converged_px: 2}

targets:
  - {name: tag_paper, type: square, side_m: 0.3, position_m: [1.3, 0, 1.5], normal_yaw_deg: 180}
  - {name: tag_ltv, type: square, side_m: 0.3, position_m: [1.3, 6, 1.5], normal_yaw_deg: 180}

mission:
  - {name: hold, duration_s: 2, goal: {distance_m: 1.0}}
  - {name: close_left, duration_s: 15, goal: {distance_m: 0.35, left_m: 0.05}}

vehicles:
  - name: uav_paper
    target: tag_paper
    initial: {goal: {distance_m: 1.0}}
    body: {mass_kg: 1.5, inertia_kgm2: [0.034, 0.046, 0.098], allow_nonphysical_inertia: true}
    rotors: {arm_length_m: 0.25, max_thrust_n: 14.715}
    controller:
      type: ibvs_mpc
      ibvs: {gain: 1.5, depth: current, min_features: 4}

  - name: uav_ltv
    target: tag_ltv
    initial: {goal: {distance_m: 1.0}}
    body: {mass_kg: 1.5, inertia_kgm2: [0.034, 0.046, 0.098], allow_nonphysical_inertia: true}
    rotors: {arm_length_m: 0.25, max_thrust_n: 14.715}
    controller:
      type: ibvs_ltv_mpc
      ibvs: {gain: 1.5, depth: current, min_features: 4}
      params: {horizon: 20, fov_margin_px: 20}
