# servobench::physics: Bullet (float64) rigid-body world, quadrotor bodies,
# rotors + mixer, state estimate, camera sensor, targets.
#   -> Eigen, Bullet float64, OpenCV (core, calib3d). Never a controller.
find_package(OpenCV REQUIRED COMPONENTS core calib3d)

add_library(servobench_physics
  src/attitude.cc
  src/rotor.cc
  src/mixer.cc
  src/vehicle.cc
  src/estimator.cc
  src/target.cc
  src/camera.cc
  src/world.cc
)
add_library(servobench::physics ALIAS servobench_physics)
target_include_directories(servobench_physics PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
# Debian's BulletConfig.cmake lists BulletInverseDynamics, which is not
# installed: link the float64 libraries by name. BT_USE_DOUBLE_PRECISION must
# reach every target that includes a Bullet header (PUBLIC), or btScalar
# layouts disagree and memory is corrupted silently.
target_include_directories(servobench_physics SYSTEM PUBLIC /usr/include/bullet ${OpenCV_INCLUDE_DIRS})
target_compile_definitions(servobench_physics PUBLIC BT_USE_DOUBLE_PRECISION)
target_link_libraries(servobench_physics
  PUBLIC Eigen3::Eigen ${OpenCV_LIBS}
  PRIVATE BulletDynamics-float64 BulletCollision-float64 LinearMath-float64)
