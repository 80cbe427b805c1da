# The example controller plugin `ibvs_pd` (README.md): a MODULE library
# against servobench::plugin_api (the headers; no servobench library is
# linked: servobench, servobench-server and the tests that load it provide
# those functions). Out of tree the same three lines work with the include
# directories given by hand (docs/controllers.md, "Building a plugin").
add_library(servobench_ibvs_pd MODULE ibvs_pd_plugin.cc)
target_link_libraries(servobench_ibvs_pd PRIVATE servobench::plugin_api)
# The law must round exactly as written (ibvs_pd_law.h): no fused multiply-add.
target_compile_options(servobench_ibvs_pd PRIVATE -ffp-contract=off)
# Only the SERVOBENCH_PLUGIN entry points are exported.
set_target_properties(servobench_ibvs_pd PROPERTIES CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON)
