#!/usr/bin/env bash
# Installs every Debian package servobench needs. Non-interactive, idempotent,
# quiet when everything is already present. Run as root (or with sudo).
#   tools/setup.sh               what the build and `ctest` need, Chromium included
#                                (the dashboard's browser test, label `browser`)
#   tools/setup.sh --no-browser  all but Chromium (the browser test then skips)
# (--browser, which used to add Chromium, is accepted and changes nothing.)
set -euo pipefail

PACKAGES=(
  build-essential cmake ninja-build pkg-config ccache
  lld  # the linker CMake picks when present (SERVOBENCH_LINKER=auto): the test executables link several times faster
  libeigen3-dev
  libbullet-dev
  libopencv-dev libopencv-contrib-dev
  libceres-dev libgoogle-glog-dev libgflags-dev
  libboost-system-dev libboost-dev
  libyaml-cpp-dev
  libcli11-dev
  nlohmann-json3-dev
  libspdlog-dev libfmt-dev
  libgtest-dev libgmock-dev
  libbenchmark-dev
  coinor-libipopt-dev
  gnuplot-nox
  jq curl  # the dashboard's browser test drives the API with them
  libsqlite3-dev
  libopenmpi-dev openmpi-bin
  clang libclang-rt-14-dev  # libFuzzer for tests/fuzz/run.sh (libclang_rt.fuzzer*.a)
  # client/python: its tests, the offline `pip install --no-build-isolation`
  # check (pip, setuptools, wheel) and the optional numpy paths.
  python3 python3-pip python3-setuptools python3-wheel python3-venv python3-numpy
)

browser=1
for arg in "$@"; do
  case $arg in
    --browser) browser=1 ;;
    --no-browser) browser=0 ;;
    *) echo "setup: unknown option '$arg' (accepted: --no-browser)" >&2; exit 2 ;;
  esac
done
if [ $browser -eq 1 ]; then
  PACKAGES+=(chromium)  # tests/server/http_browser_test.sh and its screenshots
fi

missing=()
for p in "${PACKAGES[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if [ ${#missing[@]} -eq 0 ]; then
  exit 0
fi

SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
echo "setup: installing ${#missing[@]} package(s): ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
echo "setup: done"
