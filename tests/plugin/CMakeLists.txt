# Controller plugins: the loader (server/plugin), the example plugin
# examples/plugin_ibvs_pd and its law, and --plugin / --plugin-dir through
# the executables.

# Test plugins, built into tests/plugin/plugins/ of the build tree: one
# library per variant of plugins/test_plugin.cc (its header says what each does).
function(servobench_test_plugin name source)
  add_library(${name} MODULE ${CMAKE_CURRENT_SOURCE_DIR}/plugins/${source})
  target_link_libraries(${name} PRIVATE servobench::plugin_api)
  target_compile_definitions(${name} PRIVATE ${ARGN})
  set_target_properties(${name} PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}/plugins
                                           CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON)
endfunction()
servobench_test_plugin(test_plugin_hover test_plugin.cc)
servobench_test_plugin(test_plugin_abi_999 test_plugin.cc TEST_PLUGIN_ABI_VERSION=999)
servobench_test_plugin(test_plugin_foreign_signature test_plugin.cc TEST_PLUGIN_FOREIGN_SIGNATURE)
servobench_test_plugin(test_plugin_named_remote test_plugin.cc TEST_PLUGIN_TYPE_NAME="remote")
servobench_test_plugin(test_plugin_named_ibvs_mpc test_plugin.cc TEST_PLUGIN_TYPE_NAME="ibvs_mpc")
servobench_test_plugin(test_plugin_second_ibvs_mpc test_plugin.cc TEST_PLUGIN_SECOND_NAME="ibvs_mpc")
servobench_test_plugin(test_plugin_registers_none test_plugin.cc TEST_PLUGIN_REGISTERS_NONE)
servobench_test_plugin(test_plugin_throws test_plugin.cc TEST_PLUGIN_THROWS)
servobench_test_plugin(test_not_a_plugin not_a_plugin.cc)
set(servobench_test_plugins test_plugin_hover test_plugin_abi_999 test_plugin_foreign_signature
    test_plugin_named_remote test_plugin_named_ibvs_mpc test_plugin_second_ibvs_mpc test_plugin_registers_none
    test_plugin_throws test_not_a_plugin)

# The law of ibvs_pd against the repository's IBVS and Eigen (no plugin
# loaded): compiled as the plugin compiles it (no fused multiply-add).
servobench_add_test(plugin ibvs_pd_law LIBS servobench::controllers)
target_include_directories(plugin_ibvs_pd_law_test PRIVATE ${PROJECT_SOURCE_DIR}/examples/plugin_ibvs_pd)
target_compile_options(plugin_ibvs_pd_law_test PRIVATE -ffp-contract=off)

# LoadPlugin / LoadPluginDir in-process: the test executable is a plugin host.
servobench_add_test(plugin plugin_loader LIBS servobench::plugin)
servobench_plugin_host(plugin_plugin_loader_test)
target_include_directories(plugin_plugin_loader_test PRIVATE ${PROJECT_SOURCE_DIR}/examples/plugin_ibvs_pd)
target_compile_options(plugin_plugin_loader_test PRIVATE -ffp-contract=off)
add_dependencies(plugin_plugin_loader_test servobench_ibvs_pd ${servobench_test_plugins})

# `servobench run|controllers --plugin`, `servobench-server --plugin-dir` and
# `submit`, through the executables.
servobench_add_test(plugin cli E2E LIBS servobench::service)
add_dependencies(plugin_cli_test servobench servobench-server servobench_ibvs_pd ${servobench_test_plugins})
