controllers: [ibvs_mpc]
scenarios: [{file: ../../../scenarios/paper_sim.yaml, trials: 0}]
