#!/usr/bin/env bash
# tests/fuzz/run.sh SECONDS [TARGET...]
#
# Builds the libFuzzer targets (clang, -fsanitize=fuzzer,address,undefined)
# in their own tree (build-fuzz/, override with FUZZ_BUILD_DIR), seeds one
# corpus per target, runs each target for SECONDS on one core, and copies
# every crash / timeout / out-of-memory input into
# tests/fuzz/regressions/<target>/, where the normal ctest
# (fuzz_replay_test) replays it from then on.
#
# Corpora (build-fuzz/corpus/<target>/, kept between runs) are seeded from
#   tests/fuzz/seeds/<target>/          the committed seed set (all targets)
#   scenarios/*.yaml, tests/bad_inputs  scenario
#   server/PROTOCOL.md '>' lines        protocol
#   `servobench run --log` flight logs  flight_log (needs build/client/servobench,
#                                       override with SERVOBENCH_BIN)
#   tests/data/px4-ulog/*.ulg          ulog
#   (http: its committed seeds only; the stored jobs it asks for are the harness's)
# TARGET defaults to every target the tree has (protocol, scenario,
# flight_log, ulog, http; those whose code is in the tree).
# Each run's libFuzzer log is build-fuzz/logs/<target>.log; the script prints
# the final executions, cov and ft per target.
set -euo pipefail
cd "$(dirname "$0")/../.."
root=$(pwd)
seconds=${1:?usage: tests/fuzz/run.sh SECONDS [TARGET...]}
shift
build=${FUZZ_BUILD_DIR:-$root/build-fuzz}
cxx=${FUZZ_CXX:-clang++}
jobs=${FUZZ_JOBS:-2}

echo "== configure + build the fuzz tree ($build, $cxx) =="
cmake -S "$root" -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=Release -DCMAKE_CXX_COMPILER="$cxx" \
  -DSERVOBENCH_FUZZ=ON -DSERVOBENCH_BUILD_TESTS=OFF -DSERVOBENCH_BUILD_BENCH=OFF \
  ${CMAKE_CXX_COMPILER_LAUNCHER:+-DCMAKE_CXX_COMPILER_LAUNCHER=$CMAKE_CXX_COMPILER_LAUNCHER} >/dev/null
available=()
all_targets=$(ninja -C "$build" -t targets all 2>/dev/null || true)
for t in protocol scenario flight_log ulog http; do
  if grep -q "^fuzz_$t:" <<<"$all_targets"; then available+=("$t"); fi
done
targets=("$@")
if [ ${#targets[@]} -eq 0 ]; then targets=("${available[@]}"); fi
for t in "${targets[@]}"; do
  if [[ ! " ${available[*]} " == *" $t "* ]]; then
    echo "run.sh: no fuzz target '$t' in this tree (have: ${available[*]})" >&2
    exit 2
  fi
done
ninja -C "$build" -j"$jobs" "${targets[@]/#/fuzz_}"

seed_corpus() {
  local t=$1 dir=$build/corpus/$1
  mkdir -p "$dir"
  if [ -d "tests/fuzz/seeds/$t" ]; then cp -n "tests/fuzz/seeds/$t"/* "$dir"/ 2>/dev/null || true; fi
  case $t in
    scenario)
      cp -n scenarios/*.yaml "$dir"/ 2>/dev/null || true
      if [ -d tests/bad_inputs/scenario ]; then
        for f in tests/bad_inputs/scenario/*.yaml; do cp -n "$f" "$dir/bad_$(basename "$f")"; done
      fi
      ;;
    protocol)
      local i=0
      while IFS= read -r line; do
        i=$((i + 1))
        printf '%s' "$line" > "$dir/protocol_md_$i.jsonl"
      done < <(grep '^> ' server/PROTOCOL.md | sed 's/^> //')
      if [ -d tests/bad_inputs/request ]; then
        for f in tests/bad_inputs/request/*.jsonl; do cp -n "$f" "$dir/bad_$(basename "$f")"; done
      fi
      ;;
    flight_log)
      local bin=${SERVOBENCH_BIN:-$root/build/client/servobench}
      if [ -x "$bin" ]; then
        for s in kinematic paper_real; do
          # The first 300 rows (3 s of flight): enough to cover every column, small enough to mutate fast.
          if [ ! -f "$dir/run_$s.csv" ] && "$bin" run "scenarios/$s.yaml" --log "$build/logs/run_$s.csv" -q >/dev/null 2>&1; then
            head -n 301 "$build/logs/run_$s.csv" > "$dir/run_$s.csv"
          fi
        done
      else
        echo "run.sh: $bin not built: flight_log seeded from tests/fuzz/seeds only" >&2
      fi
      if [ -d tests/bad_inputs/log ]; then
        for f in tests/bad_inputs/log/*.csv; do [ -e "$f" ] && cp -n "$f" "$dir/bad_$(basename "$f")"; done
      fi
      ;;
    ulog)
      for f in tests/data/px4-ulog/*.ulg; do [ -e "$f" ] && cp -n "$f" "$dir/"; done
      ;;
  esac
}

mkdir -p "$build/logs" "$build/artifacts"
summary=()
for t in "${targets[@]}"; do
  seed_corpus "$t"
  art=$build/artifacts/$t
  mkdir -p "$art"
  echo "== fuzz_$t for $seconds s (corpus $(ls "$build/corpus/$t" | wc -l) files) =="
  # -timeout: one input taking 10 s is a hang; -rss_limit_mb: 2 GB is an
  # out-of-memory. One process on one core (the machine is shared).
  dict=""
  if [ -f "tests/fuzz/$t.dict" ]; then dict="-dict=tests/fuzz/$t.dict"; fi
  set +e
  taskset -c "${FUZZ_CPU:-0}" "$build/tests/fuzz/fuzz_$t" "$build/corpus/$t" -max_total_time="$seconds" \
    -timeout=10 -rss_limit_mb=2048 -max_len="${FUZZ_MAX_LEN:-65536}" -print_final_stats=1 \
    -artifact_prefix="$art/" $dict > "$build/logs/$t.log" 2>&1
  rc=$?
  set -e
  found=0
  for f in "$art"/crash-* "$art"/timeout-* "$art"/oom-* "$art"/leak-*; do
    [ -e "$f" ] || continue
    mkdir -p "tests/fuzz/regressions/$t"
    cp -n "$f" "tests/fuzz/regressions/$t/"
    found=$((found + 1))
  done
  stats=$(grep -E '^#[0-9]+.*(DONE|cov:)' "$build/logs/$t.log" | tail -n 1 || true)
  runs=$(grep -E '^stat::number_of_executed_units' "$build/logs/$t.log" | awk '{print $2}' || true)
  summary+=("$t: exit $rc, executions ${runs:-?}, last status: ${stats:-none}; inputs kept: $found")
done
echo "== summary =="
printf '%s\n' "${summary[@]}"
echo "(kept inputs are in tests/fuzz/regressions/<target>/; logs in $build/logs/)"
