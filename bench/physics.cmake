# Included from bench/CMakeLists.txt: the physics micro-benchmark (our cost per
# vehicle-step next to a bare Bullet step measured in the same run).
if(TARGET servobench::physics)
  find_package(benchmark REQUIRED)
  add_executable(physics_benchmark ${CMAKE_CURRENT_LIST_DIR}/physics_benchmark.cc)
  # The bare-Bullet baseline includes Bullet headers directly, hence the
  # float64 libraries here too (BT_USE_DOUBLE_PRECISION set here, as physics/ keeps it private).
  target_link_libraries(physics_benchmark PRIVATE servobench::physics benchmark::benchmark
    BulletDynamics-float64 BulletCollision-float64 LinearMath-float64)
  target_include_directories(physics_benchmark SYSTEM PRIVATE /usr/include/bullet)
  target_compile_definitions(physics_benchmark PRIVATE BT_USE_DOUBLE_PRECISION)
endif()
