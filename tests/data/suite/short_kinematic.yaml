# `servobench suite` tests: kinematic vehicles only (no controller type
# applies), 3 s.
name: short_kinematic
seed: 3
targets:
  - {name: tag0, type: square, side_m: 0.3, position_m: [1.3, 0, 1.5]}
vehicles:
  - name: camera0
    model: kinematic
    initial: {goal: {distance_m: 1.4, left_m: 0.05}}
    controller:
      ibvs: {gain: 2.0, depth: desired}
    mission:
      - {name: converge, duration_s: 3, goal: {distance_m: 1.3}}
