# servobench::estimation: flight logs (servobench's CSV, PX4 ULog) and the
# Ceres identification of inertia and thrust mapping.
#   -> Eigen, Ceres. Never yaml-cpp, Asio, Bullet or OpenCV (docs/architecture.md).
find_package(Ceres 2.0 REQUIRED)

add_library(servobench_estimation src/flight_log.cc src/identification.cc src/identification_model.cc src/identification_log.cc src/ulog.cc src/ulog_export.cc src/ulog_values.cc src/flight_intervals.cc src/motor_fit.cc)
add_library(servobench::estimation ALIAS servobench_estimation)
target_include_directories(servobench_estimation PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_link_libraries(servobench_estimation PUBLIC Eigen3::Eigen servobench::common PRIVATE Ceres::ceres)
