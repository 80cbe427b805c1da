name: bad
targets:
  - {name: tag0, side_m: 0.3, position_m: [1.3, 0, 1.5]}
vehicles:
  - name: v0
    body: {mass_kg: 1.5}
    controller: {type: ibvs_pid, pid: {min_thrust_n: 20}}
    mission:
      - {duration_s: 1, goal: {distance_m: 1.3}}
