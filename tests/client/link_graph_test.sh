#!/usr/bin/env bash
# The CLI's link graph (server/CMakeLists.txt): `servobench` links neither
# SQLite nor the service. Checked on the binary itself: no libsqlite3 among
# its NEEDED entries, no sqlite3_* symbol it defines or imports, and no
# symbol of the service's classes (Service, ResultStore, Session).
# (`ldd` does list libsqlite3: Debian's OpenCV videoio pulls in GDAL and
# PROJ, which need it. That is OpenCV's dependency, not servobench's.)
# Usage: link_graph_test.sh PATH/TO/servobench
set -u
bin=${1:?usage: link_graph_test.sh PATH/TO/servobench}
fail=0
needed=$(readelf -d "$bin" | grep NEEDED) || { echo "readelf failed on $bin"; exit 1; }
[ -n "$needed" ] || { echo "no NEEDED entries in $bin: not a dynamic executable?"; exit 1; }
if grep -qi sqlite <<<"$needed"; then
  echo "FAIL: $bin has SQLite among its NEEDED libraries:"; grep -i sqlite <<<"$needed"; fail=1
fi
symbols=$(nm -C "$bin" 2>/dev/null; nm -D -C "$bin" 2>/dev/null)
[ -n "$symbols" ] || { echo "nm found no symbols in $bin"; exit 1; }
# A positive control: a symbol the CLI must have (the scenario loader).
if ! grep -q 'servobench::server::ParseScenario' <<<"$symbols"; then
  echo "FAIL: nm does not show servobench::server::ParseScenario in $bin; the check below would prove nothing"; fail=1
fi
if grep -q 'sqlite3_' <<<"$symbols"; then
  echo "FAIL: $bin defines or imports sqlite3_ symbols:"; grep 'sqlite3_' <<<"$symbols" | head; fail=1
fi
if grep -qE 'servobench::server::(Service|ResultStore|Session)::' <<<"$symbols"; then
  echo "FAIL: $bin contains the service's classes:"
  grep -E 'servobench::server::(Service|ResultStore|Session)::' <<<"$symbols" | head; fail=1
fi
[ "$fail" = 0 ] && echo "ok: $bin links no SQLite and no service code ($(wc -l <<<"$needed") NEEDED libraries)"
exit $fail
