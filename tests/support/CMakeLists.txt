# Test-only support code. servobench_test_support holds the Ipopt reference
# solvers for the MPC QP (reference_qp.h) and the LTV MPC QP (reference_ltv_qp.h), built on one
# Ipopt TNLP and runner (ipopt_qp.h): an independent, general-purpose
# interior-point solve of the same problem, used to check the structured
# solver in controllers/. Nothing outside tests/ may link it.
# servobench_allocation_counter replaces operator new in the binary that
# links it (allocation_counter.h), for the "allocates nothing" tests.
add_library(servobench_allocation_counter OBJECT allocation_counter.cc)
target_include_directories(servobench_allocation_counter PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})

find_package(PkgConfig REQUIRED)
pkg_check_modules(IPOPT REQUIRED IMPORTED_TARGET ipopt)

add_library(servobench_test_support STATIC ipopt_qp.cc reference_qp.cc reference_ltv_qp.cc)  # ibvs_mpc's QP, the LTV QP
target_include_directories(servobench_test_support PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
# Ipopt stays PRIVATE: reference_qp.h does not include any Ipopt header.
target_link_libraries(servobench_test_support
  PUBLIC servobench::controllers
  PRIVATE PkgConfig::IPOPT)

servobench_add_test(support reference_qp LIBS servobench_test_support)
