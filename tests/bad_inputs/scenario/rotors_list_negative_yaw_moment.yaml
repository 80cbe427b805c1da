name: bad
targets:
  - {name: tag0, side_m: 0.3, position_m: [1.3, 0, 1.5]}
vehicles:
  - name: v0
    body: {mass_kg: 1.5}
    rotors:
      list:
        - {position_m: [0.13, -0.22, 0], spin: ccw}
        - {position_m: [-0.13, 0.20, 0], spin: ccw, yaw_moment_per_thrust_m: -0.02}
        - {position_m: [0.13, 0.22, 0], spin: cw}
        - {position_m: [-0.13, -0.20, 0], spin: cw}
    mission:
      - {duration_s: 1, goal: {distance_m: 1.3}}
