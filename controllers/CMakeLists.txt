# servobench::common: the pieces every library may use: Result<T>, the one
# error idiom (common/include/servobench/common/result.h, header-only), and
# the rotor geometry (rotor_geometry.h; what factors or inverts the
# allocation is compiled once, in common/src/rotor_geometry.cc, not in every
# unit that includes the header). It lives here because controllers/ is the
# dependency-free core; estimation/ links it too without linking the
# controllers.
add_library(servobench_common STATIC common/src/rotor_geometry.cc)
add_library(servobench::common ALIAS servobench_common)
target_include_directories(servobench_common PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/common/include>)
target_link_libraries(servobench_common PUBLIC Eigen3::Eigen)

# servobench::controllers: plain Eigen, no sockets, YAML, Bullet or OpenCV.
add_library(servobench_controllers
  src/quadrotor_model.cc
  src/discretization.cc
  src/riccati.cc
  src/mpc_qp_setup.cc
  src/mpc_qp_solve.cc
  src/ibvs.cc
  src/image_dynamics.cc
  src/ltv_qp.cc
  src/ltv_qp_riccati.cc
  src/ltv_mpc.cc
  src/velocity_reference.cc
  src/pid.cc
  src/visual_servo_controller.cc
  src/excitation.cc
  src/offset_free.cc
  src/params.cc
  src/controller.cc
  src/command_tracker.cc
  src/rotor_lag_compensation.cc
)
add_library(servobench::controllers ALIAS servobench_controllers)
target_include_directories(servobench_controllers PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_link_libraries(servobench_controllers PUBLIC Eigen3::Eigen servobench::common)

# servobench::plugin_api: what a controller plugin compiles against
# (servobench/controllers/plugin.h, docs/controllers.md): these headers and
# Eigen, and no library. A plugin's calls into servobench resolve at load
# time against the executable that loads it (servobench_plugin_host in
# server/CMakeLists.txt).
add_library(servobench_plugin_api INTERFACE)
add_library(servobench::plugin_api ALIAS servobench_plugin_api)
target_include_directories(servobench_plugin_api INTERFACE $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/common/include>)
target_link_libraries(servobench_plugin_api INTERFACE Eigen3::Eigen)
