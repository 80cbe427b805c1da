name: bad
targets:
  - {name: tag0, side_m: 0.3, position_m: [1.3, 0, 1.5]}
vehicles:
  - name: v0
    body: {mass_kg: 1.5}
    controller: {model: {rotors: {lag_compensation: {time_constant_up_s: 0.0125, time_constant_down_s: 0}}}}
    mission:
      - {duration_s: 1, goal: {distance_m: 1.3}}
