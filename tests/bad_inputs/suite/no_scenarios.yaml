controllers: [ibvs_mpc]
