controllers: [ibvs_mpc, ibvs_mpc]
scenarios: [../../../scenarios/paper_sim.yaml]
