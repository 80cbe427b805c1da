servobench_add_test(physics attitude LIBS servobench::physics)
servobench_add_test(physics rotor LIBS servobench::physics)
servobench_add_test(physics mixer LIBS servobench::physics)
servobench_add_test(physics world LIBS servobench::physics)
servobench_add_test(physics estimator LIBS servobench::physics)
# camera_test compares ProjectPoint with cv::projectPoints directly.
find_package(OpenCV REQUIRED COMPONENTS core calib3d)
servobench_add_test(physics camera LIBS servobench::physics ${OpenCV_LIBS})
target_include_directories(physics_camera_test SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})
servobench_add_test(physics kinematic_body LIBS servobench::physics)
servobench_add_test(physics validation LIBS servobench::physics)
servobench_add_test(physics marker_camera LIBS servobench::physics)
servobench_add_test(physics marker_raster LIBS servobench::physics)
# The Bullet world of World's cells against Bullet's own (an internal header of physics/).
servobench_add_test(physics quadrotor_dynamics_world
  LIBS BulletDynamics-float64 BulletCollision-float64 LinearMath-float64)
target_include_directories(physics_quadrotor_dynamics_world_test PRIVATE ${PROJECT_SOURCE_DIR}/physics/src)
target_include_directories(physics_quadrotor_dynamics_world_test SYSTEM PRIVATE /usr/include/bullet)
target_compile_definitions(physics_quadrotor_dynamics_world_test PRIVATE BT_USE_DOUBLE_PRECISION)
