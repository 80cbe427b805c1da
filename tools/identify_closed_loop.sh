#!/usr/bin/env bash
# Issue 7's closed loop, end to end (README.md, "Identification closes the
# loop"): fly the identification flight, identify the vehicle with its true
# mass, then fly paper_real (a) with the nominal belief, (b) with the
# identified model file as controller.model, (c) with the offset-free MPC
# and the nominal belief, and print the steady-state image error of every
# segment. The same pipeline runs as a ctest (server_identified_closed_loop_test,
# which asserts (b) >= 10x smaller than (a)).
#
# Usage: tools/identify_closed_loop.sh [BUILD_DIR (build)] [OUT_DIR (closed_loop)]
# Needs jq (tools/setup.sh installs it).
set -euo pipefail
cd "$(dirname "$0")/.."
build=${1:-build}
out=${2:-closed_loop}
sb="$build/client/servobench"
mkdir -p "$out"

echo "== 1. identification flight: scenarios/identify_excitation.yaml -> $out/excitation.csv"
"$sb" run scenarios/identify_excitation.yaml --log "$out/excitation.csv" --json "$out/excitation.json" -q

echo "== 2. servobench identify (true mass 1.73 kg) -> $out/model.yaml"
"$sb" identify "$out/excitation.csv" --mass-kg 1.73 -o "$out/model.yaml"

echo "== 3. paper_real: (a) nominal, (b) identified model, (c) offset-free MPC"
# paper_real.yaml ends with its inline controller.model block: replace it by
# the file reference (resolved relative to the scenario file, i.e. in $out).
awk '/^      model:$/ {exit} {print}' scenarios/paper_real.yaml |
  sed 's/^name: paper_real$/name: paper_real_identified/' > "$out/paper_real_identified.yaml"
echo "      model: model.yaml" >> "$out/paper_real_identified.yaml"
"$sb" run scenarios/paper_real.yaml --json "$out/a_nominal.json" -q
"$sb" run "$out/paper_real_identified.yaml" --json "$out/b_identified.json" -q
"$sb" run scenarios/paper_real_offset_free.yaml --json "$out/c_offset_free.json" -q

echo
echo "steady-state image error (px, mean over the last 1 s of each segment):"
jq -r -n --slurpfile a "$out/a_nominal.json" --slurpfile b "$out/b_identified.json" \
  --slurpfile c "$out/c_offset_free.json" '
  ["segment", "(a) nominal", "(b) identified", "(c) offset-free", "a/b"],
  ($a[0].vehicles[0].segments | to_entries[] | .key as $i | .value as $s |
    [$s.name,
     ($s.steady_state_px | . * 100 | round / 100),
     ($b[0].vehicles[0].segments[$i].steady_state_px | . * 100 | round / 100),
     ($c[0].vehicles[0].segments[$i].steady_state_px | . * 100 | round / 100),
     ($s.steady_state_px / $b[0].vehicles[0].segments[$i].steady_state_px | . * 10 | round / 10)])
  | @tsv' | column -t -s $'\t'
