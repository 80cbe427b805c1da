controllers: [ibvs_mpc]
scenarios: [{name: sim}]
