# a negative spin-up time constant
name: bad
targets:
  - {name: tag0, side_m: 0.3, position_m: [1.3, 0, 1.5]}
vehicles:
  - name: v0
    body: {mass_kg: 1.5}
    rotors: {lag: speed, time_constant_up_s: -0.0125, time_constant_down_s: 0.025}
    mission:
      - {duration_s: 1, goal: {distance_m: 1.3}}
