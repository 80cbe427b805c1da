# server/: one target per part. The link graph is the architecture
# (docs/architecture.md); a part may use only what it links here.
#
#   scenario  -> controllers, physics (parameter structs); yaml-cpp private
#   engine    -> scenario, controllers, physics          (no YAML, JSON, files or sockets)
#   report    -> engine, estimation, nlohmann-json; OpenCV private (the result contract, tables, CSV, logs, plots, videos)
#   protocol  -> nlohmann-json                           (the wire protocol)
#   plugin    -> controllers; dlopen private             (controller plugins, --plugin / --plugin-dir)
#   lockstep  -> protocol, controllers                   (remote controllers' messages, both ways)
#   service   -> lockstep, protocol, report, engine, scenario; Boost.Asio, SQLite private
#   http      -> service, protocol, engine, scenario; Boost.Beast (the web dashboard)
#   apps/     servobench-server (service, http, plugin), servobench-mc (engine, report, plugin, MPI)
#
# The client (client/) links scenario, engine, report, protocol, lockstep and plugin, never service.
find_package(yaml-cpp REQUIRED)
find_package(nlohmann_json 3.10 REQUIRED)
find_package(Threads REQUIRED)

function(servobench_server_part name)
  target_include_directories(servobench_${name} PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/${name}/include>)
  add_library(servobench::${name} ALIAS servobench_${name})
endfunction()

add_library(servobench_scenario scenario/src/scenario.cc scenario/src/vehicle_spec.cc scenario/src/controller_spec.cc
  scenario/src/model_file.cc scenario/src/schema.cc   # the field tables (servobench schema):
  scenario/src/schema_tables.cc scenario/src/schema_vehicle_tables.cc scenario/src/schema_controller_tables.cc
  scenario/src/montecarlo.cc scenario/src/text_file.cc
  scenario/src/render_reader.cc   # camera.render
  scenario/src/controller_override.cc scenario/src/suite.cc   # `servobench suite`: --controller, suite files
  scenario/src/sobol_sequence.cc scenario/src/saltelli_design.cc scenario/src/inverse_normal.cc)   # the Saltelli design
servobench_server_part(scenario)
target_link_libraries(servobench_scenario PUBLIC servobench::controllers servobench::physics PRIVATE yaml-cpp)

add_library(servobench_engine engine/src/episode.cc engine/src/episode_tick.cc engine/src/rendered_frame.cc engine/src/metrics.cc engine/src/mc_stats.cc engine/src/mc_runner.cc
  engine/src/sobol_indices.cc engine/src/correlation_ratio.cc engine/src/effect_shape.cc
  engine/src/mc_sensitivity.cc engine/src/findings.cc)
servobench_server_part(engine)
target_link_libraries(servobench_engine PUBLIC servobench::scenario servobench::controllers servobench::physics
                                         PRIVATE Threads::Threads)

add_library(servobench_report
  report/src/detection_plot.cc   # rendered cameras: detection vs distance and angle
  report/src/metrics_json.cc report/src/mc_json.cc report/src/tables.cc
  report/src/outputs.cc report/src/plots.cc report/src/mc_csv.cc report/src/mc_plots.cc report/src/gnuplot.cc
  report/src/sensitivity_json.cc report/src/mc_sensitivity_plots.cc
  report/src/video.cc)   # --video: camera videos (OpenCV videoio, private)
servobench_server_part(report)
find_package(OpenCV REQUIRED COMPONENTS core imgproc videoio)
target_include_directories(servobench_report SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})
target_link_libraries(servobench_report PUBLIC servobench::engine servobench::estimation nlohmann_json::nlohmann_json
                                         PRIVATE Threads::Threads opencv_core opencv_imgproc opencv_videoio)

add_library(servobench_protocol protocol/src/protocol.cc protocol/src/framing.cc protocol/src/replies.cc)
servobench_server_part(protocol)
target_link_libraries(servobench_protocol PUBLIC nlohmann_json::nlohmann_json)

add_library(servobench_plugin plugin/src/plugin_loader.cc)
servobench_server_part(plugin)
target_link_libraries(servobench_plugin PUBLIC servobench::controllers PRIVATE ${CMAKE_DL_LIBS})

# servobench_plugin_host(<executable>): an executable that loads controller
# plugins. A plugin links no servobench library (servobench::plugin_api):
# its calls into servobench (ParamReader, ControllerRegistry::Register, the
# Controller base class) resolve against the executable, so the executable
# exports its symbols and holds the whole of servobench::controllers, not
# only the objects it uses itself.
function(servobench_plugin_host target)
  set_target_properties(${target} PROPERTIES ENABLE_EXPORTS ON)
  target_link_libraries(${target} PRIVATE servobench::plugin)
  target_link_options(${target} PRIVATE
    "LINKER:--whole-archive" "$<TARGET_FILE:servobench_controllers>" "LINKER:--no-whole-archive")
endfunction()

add_library(servobench_lockstep lockstep/src/lockstep.cc)
servobench_server_part(lockstep)
target_link_libraries(servobench_lockstep PUBLIC servobench::protocol servobench::controllers)

find_package(SQLite3 REQUIRED)
find_package(Boost 1.74 REQUIRED COMPONENTS system)
add_library(servobench_service service/src/job.cc service/src/result_store.cc service/src/service.cc
  service/src/service_submit.cc service/src/service_requests.cc service/src/service_workers.cc
  service/src/remote_link.cc)
servobench_server_part(service)
target_link_libraries(servobench_service PUBLIC servobench::lockstep servobench::protocol servobench::report servobench::engine servobench::scenario
                                          PRIVATE Boost::system SQLite::SQLite3 Threads::Threads)
if(SERVOBENCH_TSAN)
  # ThreadSanitizer does not model std::atomic_thread_fence (GCC: -Wtsan), which
  # Asio's std_fenced_block uses around handler upcalls. Asio's handler queues
  # are mutex-protected (TSan sees those), so the fence adds nothing it could
  # check: use Asio's null fenced block in every TU that sees Asio (PUBLIC:
  # the tests and the client include Asio too; one definition for all, ODR).
  target_compile_definitions(servobench_service PUBLIC BOOST_ASIO_DISABLE_FENCED_BLOCK)
endif()

# The web dashboard (`servobench-server --http`): Boost.Beast on the service's
# io_context; writes go through the protocol over loopback (http_server.h).
add_library(servobench_http http/src/http_server.cc http/src/dashboard_api.cc http/src/pages.cc http/src/compare.cc
  http/src/assets.cc http/src/svg.cc http/src/replay.cc http/src/protocol_call.cc http/src/http_util.cc http/src/http_wire.cc)
servobench_server_part(http)
target_link_libraries(servobench_http PUBLIC servobench::service
                                       PRIVATE servobench::protocol servobench::engine servobench::scenario
                                               Boost::system Threads::Threads)

add_subdirectory(apps)
