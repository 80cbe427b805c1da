name: bad
targets:
  - {name: tag0, side_m: 0.3, position_m: [1.3, 0, 1.5]}
mission: [{duration_s: 1}]
vehicles:
  - &v {target: tag0, replicate: {count: [100, 100, 1], spacing_m: [2, 2, 0]}}
  - *v
  - *v
  - *v
  - *v
  - *v
  - *v
  - *v
  - *v
  - *v
