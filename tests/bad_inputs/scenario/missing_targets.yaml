name: bad
vehicles:
  - name: v0
    body: {mass_kg: 1.5}
    mission:
      - {duration_s: 1, goal: {distance_m: 1.3}}
