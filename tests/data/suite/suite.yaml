# The suite of tests/client/suite_command_test.cc: a short run, a kinematic
# scenario and a Monte Carlo of 3 trials (its file says 2).
name: test_suite
description: short scenarios for the suite tests
controllers:
  - ibvs_mpc
  - ibvs_pid
scenarios:
  - short_run.yaml
  - short_kinematic.yaml
  - {file: short_mc.yaml, trials: 3, name: mc}
