# Examples of extending servobench (docs/controllers.md).
add_subdirectory(plugin_ibvs_pd)
