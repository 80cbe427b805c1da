# Five quadrotors with different bodies and controllers in one world, each
# servoing on its own target. Vehicles stand >= 6 m apart and their moves
# are 0.5 m, so they never come near each other: every vehicle's result
# must equal running it alone (independence). Schema: scenarios/README.md.
name: multi_vehicle
description: >-
  Five vehicles (paper model, heavy, light + layout, yawed target, cascaded PID
  baseline), each with its own target and controller, in one world.
seed: 4
threads: 0
world: {physics_rate_hz: 1000, control_rate_hz: 100}
metrics: {settle_tolerance_px: 2, steady_state_window_s: 1, converged_px: 2}

targets:
  # Four targets in a row along world y, 6 m apart, facing -x ...
  - {name: tag_paper, type: square, side_m: 0.3, position_m: [1.3, 0, 1.5], normal_yaw_deg: 180}
  - {name: tag_heavy, type: square, side_m: 0.4, position_m: [1.3, 6, 2.0], normal_yaw_deg: 180}
  - name: tag_light                    # a non-square 5-point marker (type: points)
    type: points
    points_m: [[0.15, 0.10, 0], [-0.15, 0.10, 0], [-0.15, -0.10, 0], [0.15, -0.10, 0], [0.0, 0.05, 0]]
    position_m: [1.3, 12, 1.2]
    normal_yaw_deg: 180
  - {name: tag_pid, type: square, side_m: 0.3, position_m: [1.3, 18, 1.5], normal_yaw_deg: 180}
  # ... and one 20 m away facing +y, so its vehicle looks along -y (yaw -90 deg).
  - {name: tag_yawed, type: square, side_m: 0.3, position_m: [20, -2, 2.0], normal_yaw_deg: 90}

# Default mission (paper_sim's moves: away, left, up; target in view at
# every goal). Vehicles without `initial` start hovering at the first goal.
mission:
  - {name: hold, duration_s: 5, goal: {distance_m: 1.3}}
  - {name: x_away_0.5m, duration_s: 25, goal: {distance_m: 1.8}}
  - {name: y_left_0.5m, duration_s: 25, goal: {distance_m: 1.8, left_m: 0.5}}
  - {name: z_up_0.5m, duration_s: 25, goal: {distance_m: 1.8, left_m: 0.5, up_m: 0.5}}

vehicles:
  - name: uav_paper                    # paper_sim's vehicle and controller
    target: tag_paper
    body: {mass_kg: 1.5, inertia_kgm2: [0.034, 0.046, 0.098], allow_nonphysical_inertia: true}
    rotors: {arm_length_m: 0.25, max_thrust_n: 14.715}
    controller:
      type: ibvs_mpc
      ibvs: {gain: 0.5, depth: current}

  - name: uav_heavy                    # heavier, larger frame, longer horizon
    target: tag_heavy
    body: {mass_kg: 2.2, inertia_kgm2: [0.05, 0.06, 0.10]}
    rotors: {arm_length_m: 0.30, max_thrust_n: 18.0, time_constant_s: 0.04}
    controller:
      type: ibvs_mpc
      ibvs: {gain: 0.5, depth: mean}
      mpc: {horizon: 15}

  - name: uav_light                    # small + frame, faster IBVS gain, starts off its goal
    target: tag_light
    initial: {goal: {distance_m: 1.5, left_m: -0.1, up_m: 0.1}}
    body: {mass_kg: 1.0, inertia_kgm2: [0.012, 0.014, 0.024]}
    rotors: {layout: plus, arm_length_m: 0.18, max_thrust_n: 8.0, time_constant_s: 0.015}
    controller:
      type: ibvs_mpc
      ibvs: {gain: 0.7, depth: current}
      mpc: {yaw_torque_limit_nm: 0.1}
    # Its own first segment: it starts 0.2 m back, 0.1 m right and 0.1 m up
    # of the first goal (about 60 px of error), which 5 s of `hold` do not
    # remove below 2 px at eta = 0.7; 12 s do (e^(-0.7 t) 60 px < 0.5 px at t ~ 7 s).
    mission:
      - {name: approach, duration_s: 12, goal: {distance_m: 1.3}}
      - {name: x_away_0.5m, duration_s: 25, goal: {distance_m: 1.8}}
      - {name: y_left_0.5m, duration_s: 25, goal: {distance_m: 1.8, left_m: 0.5}}
      - {name: z_up_0.5m, duration_s: 25, goal: {distance_m: 1.8, left_m: 0.5, up_m: 0.5}}

  - name: uav_pid                      # the classic cascaded PID baseline, same limits
    target: tag_pid
    body: {mass_kg: 1.5, inertia_kgm2: [0.034, 0.046, 0.080]}
    rotors: {max_thrust_n: 14.715}
    controller:
      type: ibvs_pid
      ibvs: {gain: 0.5, depth: current}

  - name: uav_yawed                    # faces -y; its own, shorter mission
    target: tag_yawed
    body: {mass_kg: 1.6, inertia_kgm2: [0.036, 0.040, 0.070]}
    rotors: {max_thrust_n: 15.0}
    camera: {fx_px: 650, fy_px: 650, mount: {rpy_deg: [0, 5, 0], position_m: [0.08, 0, 0]}}
    controller:
      type: ibvs_mpc
      ibvs: {gain: 0.5}
      reference: {lever_arm: true}
    mission:
      - {name: hold, duration_s: 5, goal: {distance_m: 1.3}}
      - {name: y_left_0.5m, duration_s: 25, goal: {distance_m: 1.3, left_m: 0.5}}
      - {name: x_away_0.5m, duration_s: 25, goal: {distance_m: 1.8, left_m: 0.5}}
