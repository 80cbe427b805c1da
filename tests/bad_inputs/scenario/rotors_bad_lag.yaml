# the rotor lag acts on thrust or speed, nothing else
name: bad
targets:
  - {name: tag0, side_m: 0.3, position_m: [1.3, 0, 1.5]}
vehicles:
  - name: v0
    body: {mass_kg: 1.5}
    rotors: {lag: voltage}
    mission:
      - {duration_s: 1, goal: {distance_m: 1.3}}
