# servobench::controllers: plain Eigen, no sockets, YAML, Bullet or OpenCV.
add_library(servobench_controllers
  src/quadrotor_model.cc
  src/discretization.cc
  src/riccati.cc
  src/mpc_qp.cc
  src/ibvs.cc
  src/velocity_reference.cc
  src/pid.cc
  src/visual_servo_controller.cc
  src/excitation.cc
  src/offset_free.cc
)
add_library(servobench::controllers ALIAS servobench_controllers)
target_include_directories(servobench_controllers PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_link_libraries(servobench_controllers PUBLIC Eigen3::Eigen)
