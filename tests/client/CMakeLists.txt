if(TARGET servobench_test_support)
  servobench_add_test(client mpc_bench LIBS servobench::client servobench_test_support)
endif()
