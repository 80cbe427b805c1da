// A shared library that is no servobench plugin: it defines no entry point
// of servobench/controllers/plugin.h (the loader must say so).
extern "C" __attribute__((visibility("default"))) int not_a_servobench_plugin(void) { return 42; }
