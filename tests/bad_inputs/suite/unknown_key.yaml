controllers: [ibvs_mpc]
scenarios: [../../../scenarios/paper_sim.yaml]
trails: 5
