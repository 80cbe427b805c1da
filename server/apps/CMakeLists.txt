find_package(CLI11 REQUIRED)

# The service executable (server/PROTOCOL.md, docs/service.md).
add_executable(servobench-server server_main.cc)
target_link_libraries(servobench-server PRIVATE servobench::service servobench::http CLI11::CLI11)
servobench_plugin_host(servobench-server)   # --plugin-dir

# Monte Carlo over MPI ranks (OpenMPI from Debian), when MPI is there.
find_package(MPI COMPONENTS CXX)
if(MPI_CXX_FOUND)
  add_executable(servobench-mc mc_mpi_main.cc)
  target_link_libraries(servobench-mc PRIVATE servobench::report servobench::scenario CLI11::CLI11 MPI::MPI_CXX)
  servobench_plugin_host(servobench-mc)   # --plugin, as `servobench mc --plugin`
  # Its only test (tests/server, mc_mpi) is not built in the ASan + UBSan
  # tree, so there `all` leaves it out (a compile and a link fewer);
  # `ninja servobench-mc` still builds it.
  if(SERVOBENCH_SANITIZE)
    set_target_properties(servobench-mc PROPERTIES EXCLUDE_FROM_ALL TRUE)
  endif()
endif()
