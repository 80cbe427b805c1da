# Detection range of the rendered camera (docs/rendered_camera.md): an ideal
# kinematic camera (the IBVS law alone) steps around and then away from a
# 0.3 m ArUco marker, seen through the ZED-like rendered camera of
# paper_real_rendered. `servobench run scenarios/detection_range.yaml
# --plots DIR` draws DIR/scout_detection.png: detection rate and corner
# error against distance and viewing angle. Beyond the detection range the
# features are lost and the camera stops where it lost them.
name: detection_range
description: >-
  A kinematic camera steps to 30, 50 and 65 degrees off the marker's normal
  at 2 m, back, then away to 16 m: detection rate and corner error against
  distance and angle.
seed: 5
world: {physics_rate_hz: 1000, control_rate_hz: 100}
metrics: {settle_tolerance_px: 2, steady_state_window_s: 1, converged_px: 2}

targets:
  - {name: tag0, type: square, side_m: 0.3, position_m: [0, 0, 1.5], normal_yaw_deg: 180}

vehicles:
  - name: scout
    target: tag0
    model: kinematic
    initial: {goal: {distance_m: 2.0}}
    camera:
      fx_px: 700
      fy_px: 700
      cx_px: 640
      cy_px: 360
      width_px: 1280
      height_px: 720
      pixel_noise_px: 0
      render:
        marker: {family: aruco_4x4_50, id: 0, size_m: 0.3, quiet_zone_m: 0.06}
        background_level: 0.35
        white_level: 0.85
        black_level: 0.05
        exposure_ms: 5
        electrons_per_ms: 2400
        gain_dn_per_e: 0.02
        gamma: 2.2
        read_noise_e: 5
        shot_noise: true
        vignetting: 0.15
        blur_samples: 4
    controller:
      ibvs: {gain: 1.0, depth: desired}
    # On a 2 m circle: distance 2 cos(a), left 2 sin(a), yawed -a to face the marker.
    mission:
      - {name: front_2m, duration_s: 4, goal: {distance_m: 2.0}}
      - {name: angle_30, duration_s: 6, goal: {distance_m: 1.732, left_m: 1.0, yaw_deg: -30}}
      - {name: angle_50, duration_s: 6, goal: {distance_m: 1.286, left_m: 1.532, yaw_deg: -50}}
      - {name: angle_65, duration_s: 6, goal: {distance_m: 0.845, left_m: 1.813, yaw_deg: -65}}
      - {name: back_to_front, duration_s: 8, goal: {distance_m: 2.0}}
      - {name: away_3m, duration_s: 5, goal: {distance_m: 3.0}}
      - {name: away_4m, duration_s: 5, goal: {distance_m: 4.0}}
      - {name: away_6m, duration_s: 5, goal: {distance_m: 6.0}}
      - {name: away_8m, duration_s: 5, goal: {distance_m: 8.0}}
      - {name: away_10m, duration_s: 5, goal: {distance_m: 10.0}}
      - {name: away_12m, duration_s: 5, goal: {distance_m: 12.0}}
      - {name: away_14m, duration_s: 5, goal: {distance_m: 14.0}}
      - {name: away_16m, duration_s: 5, goal: {distance_m: 16.0}}
