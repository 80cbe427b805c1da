name: bad
targets:
  - {name: tag0, side_m: 0.3, position_m: [1.3, 0, 1.5]}
vehicles:
  - name: v0
    camera:
      render: {background: {image: /dev/null, size_m: [2, 2]}}
    mission:
      - {duration_s: 1, goal: {distance_m: 1.3}}
