# servobench::estimation: flight logs (servobench's CSV, PX4 ULog) and the
# Ceres identification of inertia and thrust mapping.
#   -> Eigen, Ceres. Never yaml-cpp, Asio, Bullet or OpenCV (DESIGN.md).
find_package(Ceres 2.0 REQUIRED)

set(SERVOBENCH_ESTIMATION_SOURCES)

# --- flight-log CSV (flight_log.h) ---
list(APPEND SERVOBENCH_ESTIMATION_SOURCES src/flight_log.cc)

# --- identification (identification.h) ---
list(APPEND SERVOBENCH_ESTIMATION_SOURCES src/identification.cc)

# --- PX4 ULog (ulog.h) ---
list(APPEND SERVOBENCH_ESTIMATION_SOURCES src/ulog.cc src/ulog_export.cc)

if(SERVOBENCH_ESTIMATION_SOURCES)
  add_library(servobench_estimation ${SERVOBENCH_ESTIMATION_SOURCES})
  target_include_directories(servobench_estimation PUBLIC
    $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
  target_link_libraries(servobench_estimation PUBLIC Eigen3::Eigen PRIVATE Ceres::ceres)
else()  # headers only, until the first source lands
  add_library(servobench_estimation INTERFACE)
  target_include_directories(servobench_estimation INTERFACE
    $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
  target_link_libraries(servobench_estimation INTERFACE Eigen3::Eigen)
endif()
add_library(servobench::estimation ALIAS servobench_estimation)
