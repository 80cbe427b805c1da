controllers: [ibvs_mpc]
scenarios: [does_not_exist.yaml]
