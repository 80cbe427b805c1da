name: bad
targets:
  - {name: tag0, side_m: 0.3, position_m: [1.3, 0, 1.5]}
vehicles:
  - name: v0
    body: {mass_kg: 1.5}
    mission:
      - {duration_s: 1, goal: {distance_m: 1.3}}
montecarlo:
  design: sobol_saltelli
  trials: 100
  parameters:
    - {path: 'vehicles[0].body.mass_kg', distribution: uniform, low: -0.1, high: 0.1}
