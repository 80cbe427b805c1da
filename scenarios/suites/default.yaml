# The standard set of `servobench suite` (docs/suite.md): every scenario
# below flown with each controller, one table. Paths are relative to this
# file. Run: servobench suite [scenarios/suites/default.yaml] [--controller TYPE[:PARAMS]]...
name: default
description: >-
  The paper's simulation and real-vehicle cases, five different vehicles in
  one world, the ideal kinematic camera, and the Monte Carlo robustness set
  (200 trials) with each controller, the LTV MPC (docs/ltv_mpc.md) included.

# Flown when the command line names no --controller: the built-ins.
controllers:
  - ibvs_mpc
  - ibvs_pid
  - ibvs_mpc_offset_free
  - ibvs_ltv_mpc

scenarios:
  - ../paper_sim.yaml
  - ../paper_real.yaml
  - ../multi_vehicle.yaml
  # Kinematic vehicles only: no controller type applies, so it is flown once
  # and shown under the pseudo-controller "(kinematic)".
  - ../kinematic.yaml
  # Its `variants:` are dropped (the controller is the variable); its
  # `montecarlo:` trials and sampled parameters stay.
  - {file: ../mc_robustness.yaml, trials: 200}
