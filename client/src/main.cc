// servobench: the command-line front end.
//
//   servobench run SCENARIO.yaml [--json FILE] [--csv DIR] [--plots DIR] [--video DIR] [--log FILE] [--seed N] [--threads K]
//                  [--plugin LIB.so ...]
//   servobench mc SCENARIO.yaml [--trials N] [--jobs K] [--json FILE] [--plugin LIB.so ...]
//   servobench controllers [--plugin LIB.so ...]
//   servobench schema [--block NAME] [--update FILE.md]
//   servobench bench run SCENARIO.yaml [--repeat R] [--threads K] [--json FILE]
//   servobench suite [SUITE.yaml] [--controller TYPE[:PARAMS]]... [--plugin LIB.so]... [--server HOST:PORT]
//                    [--token-file F] [--trials N] [--jobs K] [--json FILE] [-q]
//   servobench submit SCENARIO.yaml [--server HOST:PORT] [--json FILE] [--detach] [--seed N] [--token-file F]
//   servobench fly SCENARIO.yaml --server HOST:PORT --controller TYPE [--params YAML] [--json FILE] [--mc]
//   servobench status|cancel|result JOB --server HOST:PORT
//   servobench results list|show JOB|compare JOB JOB|resubmit JOB --server HOST:PORT
//   servobench identify LOG.(csv|ulg) --mass-kg M [--geometry FILE] [--json FILE] -o MODEL.yaml
//   servobench log info FILE.ulg [--json] | log messages FILE.ulg
//   servobench log export FILE.ulg --csv OUT.csv [--mapping MAP.yaml] [--rate-hz R]
//   servobench bench mpc [--horizon N] [--terminal riccati|equality|soft]
//                        [--seeds K] [--repeat R] [--json FILE] [--horizon-sweep]
//   servobench bench mpc --controller ibvs_ltv_mpc [--horizon N] [--seeds K] [--steps S] [--repeat R] [--json FILE]
#include "cli_commands.h"

int main(int argc, char** argv) {
  CLI::App app{"servobench: image-based visual servoing of quadrotors with linear MPC, benchmarked.\n"
               "Implements Roque et al., \"Fast Model Predictive Image-Based Visual Servoing for Quadrotors\".\n"
               "Documentation: docs/cli.md; scenario schema: scenarios/README.md."};
  app.require_subcommand(1);
  app.set_version_flag("--version", "servobench 0.1.0");
  int rc = 0;
  using namespace servobench::cli;
  CLI::App* bench = AddBenchMpcCommand(app, rc);
  AddIdentifyCommand(app, rc);
  AddLogCommands(app, rc);
#ifdef SERVOBENCH_HAVE_SERVER
  AddRunCommand(app, rc);
  AddMcCommand(app, rc);
  AddSuiteCommand(app, rc);
  AddServiceCommands(app, rc);
  AddControllersCommand(app, rc);
  AddSchemaCommand(app, rc);
  AddFlyCommand(app, rc);
  AddBenchRunCommand(bench, rc);
#else
  (void)bench;
#endif
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    // --help / --version exit 0; every usage error exits 2 (as bad input does).
    return app.exit(e) == 0 ? 0 : 2;
  }
  return rc;
}
