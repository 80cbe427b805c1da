// Runs examples/plugin_ibvs_pd/ibvs_pd_law.h on cases read from stdin and
// prints its outputs, every double as a C99 hex float (exact), so that
// test_ibvs_pd_law.py can check that examples/python_ibvs.py computes
// bit-identical commands.
//
// One case per line, all numbers as hex floats (strtod reads them):
//   gain kv kp[3] kd[3] max_tilt_rad max_speed_mps
//   mass J[3] g R_BC[9 rows]
//   v_W[3] q_WB[4] rpy[3] omega_B[3] goal_yaw
//   N, then N x (x y depth x_goal y_goal valid)
// Output per case: wrench[4] v_c[6] v_ref[3] num_used servoing.
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

#include "ibvs_pd_law.h"

namespace {

double Next(std::istringstream& in) {
  std::string token;
  if (!(in >> token)) {
    std::fprintf(stderr, "ibvs_pd_law_check: a case line ended early\n");
    std::exit(2);
  }
  return std::strtod(token.c_str(), nullptr);
}

}  // namespace

int main() {
  std::string line;
  while (std::getline(std::cin, line)) {
    if (line.empty()) continue;
    std::istringstream in(line);
    ibvs_pd::Gains gains;
    gains.gain = Next(in);
    gains.kv = Next(in);
    for (double& v : gains.kp_att) v = Next(in);
    for (double& v : gains.kd_att) v = Next(in);
    gains.max_tilt_rad = Next(in);
    gains.max_speed_mps = Next(in);
    ibvs_pd::Vehicle vehicle;
    vehicle.mass_kg = Next(in);
    for (double& v : vehicle.inertia_kgm2) v = Next(in);
    vehicle.gravity_mps2 = Next(in);
    for (auto& row : vehicle.R_BC)
      for (double& v : row) v = Next(in);
    ibvs_pd::State state;
    for (double& v : state.v_W_mps) v = Next(in);
    for (double& v : state.q_WB) v = Next(in);
    for (double& v : state.rpy_rad) v = Next(in);
    for (double& v : state.omega_B_radps) v = Next(in);
    state.goal_yaw_rad = Next(in);
    const int n = static_cast<int>(Next(in));
    std::vector<ibvs_pd::Point> points(static_cast<std::size_t>(n));
    for (ibvs_pd::Point& p : points) {
      p.x = Next(in);
      p.y = Next(in);
      p.depth_m = Next(in);
      p.x_goal = Next(in);
      p.y_goal = Next(in);
      p.valid = Next(in) != 0.0;
    }
    ibvs_pd::Output out;
    ibvs_pd::Step(gains, vehicle, points.data(), n, state, out);
    for (double v : out.wrench) std::printf("%a ", v);
    for (double v : out.v_c) std::printf("%a ", v);
    for (double v : out.v_ref_W_mps) std::printf("%a ", v);
    std::printf("%d %d\n", out.num_used, out.servoing ? 1 : 0);
  }
  return 0;
}
