# servobench::server: scenario schema (yaml-cpp), episode runner, metrics,
# outputs (CSV, flight log, plots). Later: Monte Carlo engine, Asio service.
#   -> controllers, physics, yaml-cpp, nlohmann-json, OpenCV (imgproc, imgcodecs for image-plane plots)
find_package(yaml-cpp REQUIRED)
find_package(nlohmann_json 3.10 REQUIRED)
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs)
find_package(Threads REQUIRED)
find_package(SQLite3 REQUIRED)
find_package(Boost 1.74 REQUIRED COMPONENTS system)
find_package(CLI11 REQUIRED)

add_library(servobench_server
  src/scenario.cc
  src/episode.cc
  src/metrics.cc
  src/outputs.cc
  src/plots.cc
  src/protocol.cc
  src/result_store.cc
  src/job.cc
  src/service.cc
  src/text_file.cc
  src/montecarlo.cc
  src/mc_stats.cc
  src/mc_runner.cc
)
add_library(servobench::server ALIAS servobench_server)
target_include_directories(servobench_server PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_link_libraries(servobench_server
  PUBLIC servobench::controllers servobench::physics servobench::estimation nlohmann_json::nlohmann_json
  PRIVATE yaml-cpp ${OpenCV_LIBS} Threads::Threads Boost::system SQLite::SQLite3)
if(SERVOBENCH_TSAN)
  # ThreadSanitizer does not model std::atomic_thread_fence (GCC: -Wtsan), which
  # Asio's std_fenced_block uses around handler upcalls. Asio's handler queues
  # are mutex-protected (TSan sees those), so the fence adds nothing it could
  # check: use Asio's null fenced block in every TU that sees Asio (PUBLIC:
  # the tests and the client include Asio too; one definition for all, ODR).
  target_compile_definitions(servobench_server PUBLIC BOOST_ASIO_DISABLE_FENCED_BLOCK)
endif()

# The service executable (server/PROTOCOL.md, service.h).
add_executable(servobench-server src/server_main.cc)
target_link_libraries(servobench-server PRIVATE servobench::server CLI11::CLI11)

# Monte Carlo over MPI ranks (OpenMPI from Debian), when MPI is there.
find_package(MPI COMPONENTS CXX)
if(MPI_CXX_FOUND)
  add_executable(servobench-mc src/mc_mpi_main.cc)
  target_link_libraries(servobench-mc PRIVATE servobench::server CLI11::CLI11 MPI::MPI_CXX)
endif()
