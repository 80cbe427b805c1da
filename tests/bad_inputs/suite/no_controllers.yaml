controllers: []
scenarios: [../../../scenarios/paper_sim.yaml]
