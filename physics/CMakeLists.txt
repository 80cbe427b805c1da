# servobench::physics: Bullet (float64) rigid-body world, quadrotor bodies,
# rotors + mixer, state estimate, camera sensor, targets.
#   -> Eigen, Bullet float64, OpenCV (core, calib3d, imgproc, aruco from contrib; private: no public header
#      includes OpenCV, so the rest of the tree compiles without it). Never a controller.
#      imgcodecs is opened with dlopen when a textured wall is read (src/marker_background.cc), not
#      linked: its ~115 shared libraries would cost every process that links physics ~0.1 CPU s
#      at start-up (0.3 s under AddressSanitizer).
find_package(OpenCV REQUIRED COMPONENTS core calib3d imgproc imgcodecs aruco)

add_library(servobench_physics
  src/attitude.cc
  src/rotor.cc
  src/mixer.cc
  src/vehicle.cc
  src/estimator.cc
  src/target.cc
  src/camera.cc
  src/marker_camera.cc
  src/marker_background.cc
  src/marker_renderer.cc
  src/marker_raster.cc
  src/marker_edges.cc
  src/kinematic_body.cc
  src/world.cc
)
add_library(servobench::physics ALIAS servobench_physics)
target_include_directories(servobench_physics PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
# Debian's BulletConfig.cmake lists BulletInverseDynamics, which is not
# installed: link the float64 libraries by name. BT_USE_DOUBLE_PRECISION must
# reach every target that includes a Bullet header, or btScalar layouts
# disagree and memory is corrupted silently. No public header of physics/
# includes Bullet or OpenCV (world.h hides the Bullet world behind a pointer),
# so both stay private: a target that includes Bullet itself (the physics
# benchmark) sets the define on its own.
target_include_directories(servobench_physics SYSTEM PRIVATE /usr/include/bullet ${OpenCV_INCLUDE_DIRS})
target_compile_definitions(servobench_physics PRIVATE BT_USE_DOUBLE_PRECISION)
target_link_libraries(servobench_physics
  PUBLIC Eigen3::Eigen servobench::common
  PRIVATE opencv_core opencv_calib3d opencv_imgproc opencv_aruco ${CMAKE_DL_LIBS}
          BulletDynamics-float64 BulletCollision-float64 LinearMath-float64)
set_property(SOURCE src/marker_background.cc APPEND PROPERTY COMPILE_DEFINITIONS
  "SERVOBENCH_IMGCODECS_SONAME=\"$<TARGET_SONAME_FILE_NAME:opencv_imgcodecs>\"")
