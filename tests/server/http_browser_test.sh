#!/usr/bin/env bash
# The dashboard in a real browser (headless Chromium): a server with stored
# jobs (paper_sim, a Monte Carlo job, one cancelled), each page loaded with
# its script run (--dump-dom after the page's fetches), the DOM checked for
# the expected tables and values, and a screenshot of each page kept in
# ARTIFACTS (default: build/browser-artifacts). Also: the jobs page updates a
# running job's progress from the event stream, and a scenario named
# <script>alert(1)</script> is shown as text. Exit 77 (skipped) only
# without Chromium.
#   tests/server/http_browser_test.sh SERVER_EXE SOURCE_DIR [ARTIFACTS]
set -euo pipefail
server=$1 src=$2 out=${3:-$(pwd)/browser-artifacts}
browser=$(command -v chromium || command -v chromium-browser || true)
if [ -z "$browser" ]; then
  echo "SKIP: no chromium (tools/setup.sh installs Debian's chromium)"; exit 77
fi
for tool in curl jq; do  # installed by tools/setup.sh: their absence is a failure, not a skip
  command -v $tool >/dev/null || { echo "FAIL: no $tool (tools/setup.sh installs it)"; exit 1; }
done
mkdir -p "$out"
data=$(mktemp -d)
start_server() {  # log-file extra-options...; sets pid and base
  local log=$1; shift
  "$server" --listen 127.0.0.1:0 --http 127.0.0.1:0 --workers 2 --data-dir "$data/store" "$@" >"$log" 2>&1 &
  pid=$!
  for _ in $(seq 100); do grep -q "dashboard on" "$log" && break; sleep 0.1; done
  base=$(grep -o 'http://127.0.0.1:[0-9]*' "$log" | head -1)
}
trap 'kill $pid 2>/dev/null; wait $pid 2>/dev/null; rm -rf "$data"' EXIT
submit() { jq -Rs "$2" "$1" | curl -sf -H 'Content-Type: application/json' --data @- "$base/api/jobs" | jq -r .job_id; }
wait_state() { for _ in $(seq 1200); do s=$(curl -sf "$base/api/jobs/$1" | jq -r .state); [ "$s" = "$2" ] && return 0; sleep 0.1; done; echo "FAIL: $1 never $2"; exit 1; }
# A failed job for the pages: a job running when its server is killed, on a
# server that allows one attempt, is failed at the next start.
start_server "$data/first.log"
failed=$(submit "$src/scenarios/mc_robustness.yaml" '{scenario: ., kind: "montecarlo", options: {trials: 2000}}')
wait_state "$failed" running
kill -9 $pid
wait $pid 2>/dev/null || true
start_server "$data/server.log" --max-attempts 1
run=$(submit "$src/scenarios/paper_sim.yaml" '{scenario: .}')
run2=$(submit "$src/scenarios/paper_sim.yaml" '{scenario: ., options: {seed: 7}}')
ltv=$(submit "$src/scenarios/paper_sim_ltv.yaml" '{scenario: .}')
mc=$(submit "$src/scenarios/mc_robustness.yaml" '{scenario: ., kind: "montecarlo", options: {trials: 4}}')
long=$(submit "$src/scenarios/mc_robustness.yaml" '{scenario: ., kind: "montecarlo", options: {trials: 2000}}')
wait_state "$failed" failed
wait_state "$run" finished
wait_state "$run2" finished
wait_state "$ltv" finished
wait_state "$mc" finished
wait_state "$long" running
fails=0
page() {  # name path expected-strings...
  local name=$1 path=$2; shift 2
  "$browser" --headless --no-sandbox --disable-gpu --hide-scrollbars --timeout=6000 --window-size=1280,1700 \
    --screenshot="$out/$name.png" "$base$path" >/dev/null 2>&1 || true
  "$browser" --headless --no-sandbox --disable-gpu --timeout=6000 --dump-dom "$base$path" >"$out/$name.html" 2>/dev/null || true
  for want in "$@"; do
    if ! grep -qF -- "$want" "$out/$name.html"; then echo "FAIL: $name: no '$want' in the DOM"; fails=$((fails + 1)); fi
  done
  echo "page $name: $(wc -c <"$out/$name.html") bytes of DOM, screenshot $out/$name.png"
}
page jobs /jobs "data-job=\"$run\"" "<progress" "mc_robustness" "data-job=\"$failed\""
page failed "/jobs/$failed" 'failed' 'given up after 1 attempts' 'Resubmit'
page job "/jobs/$run" 'class="metrics"' 'converged' 'data-src="/jobs/' '/flightlog.csv?vehicle=uav0'
# The job page once its script has fetched the plots into place (and its screenshot then).
timeout 60 python3 "$src/tests/server/browser_dom.py" "$browser" "$base/jobs/$run" 4 "$out/job.png" >"$out/job_live.html" || true
for want in '<svg' 'Feature error' 'MPC solve time'; do
  grep -qF -- "$want" "$out/job_live.html" || { echo "FAIL: job page: no '$want' drawn in place"; fails=$((fails + 1)); }
done
# The plots fragment the job page's script fetches, on its own.
page plots "/jobs/$run/plots?vehicle=uav0" '<svg' 'Feature error' 'Image-plane tracks' 'MPC solve time'
page montecarlo "/jobs/$mc" 'Monte Carlo job' '95% interval' 'Settle time' '--trial '
page compare "/compare?ids=$run,$run2" 'Same scenario' 'class="metrics"' "$run2"
page compare_controllers "/compare?ids=$run,$ltv" 'Different scenarios' 'ibvs_ltv_mpc' 'paper_sim_ltv'
page submit /submit 'submit-form' 'textarea'
# Live progress over Server-Sent Events: the jobs page as the server renders
# it, then the same page kept open in Chromium for 5 s (browser_dom.py: the
# DOM read over the DevTools protocol; --dump-dom reads it at load). The DOM then says an event arrived ("live updates: on
# (TIME)", written only by the event handler) and the running job's progress
# bar (rebuilt by the handler from the event) is further along than in the
# page as served: the page updated itself while the job ran.
done_attr() { grep -o "data-job=\"$long\".*" "$1" | grep -o '<progress[^>]*>' | head -1 | grep -o 'value="[0-9]*"' | tr -dc 0-9; }
curl -sf "$base/jobs" >"$out/jobs_served.html"
v1=$(done_attr "$out/jobs_served.html")
timeout 60 python3 "$src/tests/server/browser_dom.py" "$browser" "$base/jobs" 5 "$out/jobs_live.png" >"$out/jobs_live.html" || true
v2=$(done_attr "$out/jobs_live.html")
echo "live progress of $long: $v1 trials as served, $v2 after the page's events"
grep -qF 'live updates: on (' "$out/jobs_live.html" || { echo "FAIL: no event-stream update reached the jobs page"; fails=$((fails + 1)); }
[ -n "$v1" ] && [ -n "$v2" ] && [ "$v2" -gt "$v1" ] || { echo "FAIL: live progress did not move ($v1 -> $v2)"; fails=$((fails + 1)); }
# A scenario named like a script is shown as text, never run (escaped in
# the HTML; the CSP would also refuse an inline script).
sed 's/^name: .*/name: "<script>alert(1)<\/script>"/' "$src/scenarios/paper_sim.yaml" >"$data/xss.yaml"
xss=$(submit "$data/xss.yaml" '{scenario: .}')
page xss "/jobs/$xss" '&lt;script&gt;alert(1)&lt;/script&gt;'
page xss_list /jobs '&lt;script&gt;alert(1)&lt;/script&gt;'
for f in xss xss_list; do
  if grep -qF '<script>alert(1)</script>' "$out/$f.html"; then echo "FAIL: $f: the scenario name is a script element"; fails=$((fails + 1)); fi
done
curl -sf -X POST -H 'Content-Type: application/json' -d '{}' "$base/api/jobs/$long/cancel" >/dev/null
[ $fails -eq 0 ] && echo "browser test passed" || exit 1
