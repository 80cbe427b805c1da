#!/usr/bin/env bash
# Writes the metrics of every shipped scenario, minus the fields that measure
# the machine, into OUTDIR (one JSON per scenario, plus a Monte Carlo summary
# of scenarios/mc_robustness.yaml), so that two builds can be compared:
#
#   tools/metrics_snapshot.sh OLD_BUILD/client/servobench /tmp/before
#   tools/metrics_snapshot.sh build/client/servobench /tmp/after
#   diff -r /tmp/before /tmp/after && echo bit-identical
#
# Numbers are printed by nlohmann-json in shortest round-trip form, so equal
# text means equal doubles. Dropped: wall_time_s, realtime_factor,
# solver.solve_us, the rendered camera's render_us_mean and detect_us_mean (run); wall_time_s, trials_per_second and the solve-time
# quantiles (Monte Carlo).
set -euo pipefail
if [ $# -ne 2 ]; then
  echo "usage: $0 SERVOBENCH_BINARY OUTDIR" >&2
  exit 2
fi
bin=$1
out=$2
root="$(cd "$(dirname "$0")/.." && pwd)"
mkdir -p "$out"
for f in "$root"/scenarios/*.yaml; do
  name=$(basename "$f" .yaml)
  "$bin" run "$f" --json "$out/$name.raw.json" -q
  jq -S 'del(.wall_time_s, .realtime_factor) | .vehicles |= map(del(.solver.solve_us))
         | walk(if type == "object" then del(.render_us_mean, .detect_us_mean) else . end)' \
    "$out/$name.raw.json" > "$out/$name.json"
  rm "$out/$name.raw.json"
done
"$bin" mc "$root/scenarios/mc_robustness.yaml" --trials 40 --jobs 2 --json "$out/mc_robustness.mc.raw.json" -q
jq -S 'del(.wall_time_s, .trials_per_second)
       | walk(if type == "object" then del(.solve_p50_us, .solve_p99_us, .solve_max_us) else . end)' \
  "$out/mc_robustness.mc.raw.json" > "$out/mc_robustness.mc.json"
rm "$out/mc_robustness.mc.raw.json"
