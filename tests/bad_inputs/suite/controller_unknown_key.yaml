controllers: [{type: ibvs_mpc, parms: {}}]
scenarios: [../../../scenarios/paper_sim.yaml]
