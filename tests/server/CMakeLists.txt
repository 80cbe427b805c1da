servobench_add_test(server scenario LIBS servobench::server)
servobench_add_test(server metrics LIBS servobench::server)
servobench_add_test(server outputs LIBS servobench::server)
servobench_add_test(server episode LIBS servobench::server)
