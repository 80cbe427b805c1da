servobench_add_test(controllers quadrotor_model LIBS servobench::controllers)
servobench_add_test(controllers discretization LIBS servobench::controllers)
servobench_add_test(controllers riccati LIBS servobench::controllers)
servobench_add_test(controllers mpc_qp LIBS servobench::controllers)
