name: bad
threads: 0
targets:
  - {name: tag0, side_m: 0.3, position_m: [1.3, 0, 1.5]}
vehicles:
  - name: v0
    body: {mass_kg: 1.5}
    mission:
      - {duration_s: 1, goal: {distance_m: 1.3}}
montecarlo:
  trials: 2
  parameters:
    - {path: 'vehicles[0].body.mass_kg', distribution: uniform, low: -0.1, high: 0.1}
variants:
  - name: a
    controller:
      junk:
        l0: &l0 [x, x, x, x, x, x, x, x, x, x]
        l1: &l1 [*l0, *l0, *l0, *l0, *l0, *l0, *l0, *l0, *l0, *l0]
        l2: &l2 [*l1, *l1, *l1, *l1, *l1, *l1, *l1, *l1, *l1, *l1]
        l3: &l3 [*l2, *l2, *l2, *l2, *l2, *l2, *l2, *l2, *l2, *l2]
        l4: &l4 [*l3, *l3, *l3, *l3, *l3, *l3, *l3, *l3, *l3, *l3]
        l5: &l5 [*l4, *l4, *l4, *l4, *l4, *l4, *l4, *l4, *l4, *l4]
        l6: &l6 [*l5, *l5, *l5, *l5, *l5, *l5, *l5, *l5, *l5, *l5]
        l7: &l7 [*l6, *l6, *l6, *l6, *l6, *l6, *l6, *l6, *l6, *l6]
