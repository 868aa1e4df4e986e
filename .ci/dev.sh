#!/usr/bin/env bash
# safetrack developer script -- the one entry point for local work and CI.
#
#   bash .ci/dev.sh setup   # system packages, .venv, (re)install the Python package if sources changed
#   bash .ci/dev.sh run     # setup + safetrack reproduce (the paper scenario) into out/paper
#   bash .ci/dev.sh test    # setup + C++ tests + install/consumer check + ruff + pytest
#   bash .ci/dev.sh bench   # setup + C++ and Python benchmarks
#   bash .ci/dev.sh docs    # setup + the documentation site (Sphinx) -> build/docs
#   bash .ci/dev.sh sanitize  # C++ tests under ASan + UBSan (clang-14; installs it if missing)
#   bash .ci/dev.sh fuzz [S]  # the libFuzzer harnesses of tests/fuzz, S seconds each (default 300)
#
# `test` also runs `sanitize` and each fuzz harness for FUZZ_SECONDS (default 20) when clang-14
# is present or can be installed (root / sudo on a dpkg system; CI is root); otherwise it says
# so and skips them (SAFETRACK_SKIP_SANITIZE=1 skips them on purpose).
#
# Environment: CI=true raises the randomized test count to 1e6;
# SAFETRACK_TEST_SEED overrides the test seed; BENCH_REPETITIONS (default 3).
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"

VENV="$ROOT/.venv"
PY="$VENV/bin/python"
STAMP="$VENV/.safetrack-stamp"
CPP_BUILD="$ROOT/build/cpp"
PREFIX="$ROOT/build/prefix"
CONSUMER_BUILD="$ROOT/build/consumer"
SAN_BUILD="$ROOT/build/sanitize"
CLANG_PACKAGES=(clang-14 libclang-rt-14-dev)

log()  { printf '\n==> %s\n' "$*"; }
info() { printf '    %s\n' "$*"; }
die()  { printf '\nERROR: %s\n' "$*" >&2; exit 1; }

as_root() {
  if [ "$(id -u)" -eq 0 ]; then
    "$@"
  elif command -v sudo >/dev/null 2>&1; then
    sudo "$@"
  else
    die "need root or sudo to run: $*"
  fi
}

pkg_installed() {
  dpkg-query -W -f='${Status}' "$1" 2>/dev/null | grep -q 'install ok installed'
}

# ---------------------------------------------------------------- setup ----

setup_system() {
  log "Checking system packages"
  local want=(libeigen3-dev doctest-dev libbenchmark-dev libtomlplusplus-dev)
  command -v c++ >/dev/null 2>&1 || want+=(g++)
  if ! command -v python3 >/dev/null 2>&1; then
    want+=(python3 python3-venv)
  elif ! python3 -c 'import venv, ensurepip' >/dev/null 2>&1; then
    want+=(python3-venv)
  fi

  if ! command -v dpkg-query >/dev/null 2>&1; then
    info "not a dpkg-based system; assuming ${want[*]} (or equivalents) are installed"
    return
  fi

  local missing=()
  for p in "${want[@]}"; do
    pkg_installed "$p" || missing+=("$p")
  done
  if [ "${#missing[@]}" -eq 0 ]; then
    info "all present"
    return
  fi
  info "installing: ${missing[*]}"
  as_root env DEBIAN_FRONTEND=noninteractive apt-get update
  as_root env DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends "${missing[@]}"
}

setup_venv() {
  log "Checking Python virtual environment (.venv)"
  if [ ! -x "$PY" ]; then
    info "creating .venv with $(python3 --version 2>&1)"
    python3 -m venv "$VENV"
    "$PY" -m pip install --quiet --upgrade pip
  else
    info "present: $("$PY" --version 2>&1)"
  fi
  if [ ! -x "$VENV/bin/cmake" ] || [ ! -x "$VENV/bin/ninja" ]; then
    info "installing cmake and ninja into .venv"
    "$PY" -m pip install --quiet cmake ninja
  fi
}

# Files whose content determines the built/installed Python package.
source_files() {
  local paths=(CMakeLists.txt pyproject.toml include bindings python src cmake lcm_types)
  if git -C "$ROOT" rev-parse --is-inside-work-tree >/dev/null 2>&1; then
    git -C "$ROOT" ls-files -co --exclude-standard -- "${paths[@]}"
  else
    local existing=()
    for p in "${paths[@]}"; do [ -e "$p" ] && existing+=("$p"); done
    [ "${#existing[@]}" -eq 0 ] || find "${existing[@]}" -type f \
      -not -path '*/__pycache__/*' -not -name '*.so' -not -name '*.pyc'
  fi | LC_ALL=C sort -u
}

source_hash() {
  {
    "$PY" --version 2>&1
    while IFS= read -r f; do
      [ -f "$f" ] || continue  # tracked but deleted in the work tree
      printf '%s\0' "$f"
      cat -- "$f"
    done < <(source_files)
  } | sha256sum | cut -d' ' -f1
}

# Build requirements from pyproject.toml, installed into .venv so that the
# package can be built without build isolation (keeps build/<wheel_tag>
# incremental across reinstalls).
build_requires() {
  "$PY" - <<'PY'
import re
try:
    import tomllib
except ImportError:
    tomllib = None
text = open("pyproject.toml", encoding="utf-8").read()
if tomllib is not None:
    reqs = tomllib.loads(text)["build-system"]["requires"]
else:
    block = re.search(r"\[build-system\].*?requires\s*=\s*\[(.*?)\]", text, re.S).group(1)
    reqs = re.findall(r"[\"']([^\"']+)[\"']", block)
print("\n".join(reqs))
PY
}

setup_package() {
  log "Checking installed safetrack package"
  local want have=""
  want="$(source_hash)"
  [ -f "$STAMP" ] && have="$(cat "$STAMP")"
  if [ "$want" = "$have" ] && "$PY" -m pip show --quiet safetrack >/dev/null 2>&1; then
    info "up to date (${want:0:12})"
    return
  fi
  info "sources changed (${have:0:12} -> ${want:0:12}); building and installing .[test]"
  local reqs=()
  mapfile -t reqs < <(build_requires)
  "$PY" -m pip install --quiet "${reqs[@]}"
  rm -f "$STAMP"
  "$PY" -m pip install --no-build-isolation ".[test]"
  printf '%s\n' "$want" > "$STAMP"
  info "installed safetrack $("$PY" -c 'import importlib.metadata as m; print(m.version("safetrack"))')"
}

setup() {
  setup_system
  setup_venv
  export PATH="$VENV/bin:$PATH"
  setup_package
}

# ------------------------------------------------------------------ C++ ----

configure_cpp() {
  local count=100000
  [ "${CI:-}" = "true" ] && count=1000000
  # A build dir created by another generator cannot be reused with Ninja.
  if [ -f "$CPP_BUILD/CMakeCache.txt" ] && \
     ! grep -q '^CMAKE_GENERATOR:INTERNAL=Ninja$' "$CPP_BUILD/CMakeCache.txt"; then
    info "removing $CPP_BUILD (configured with another generator)"
    rm -rf "$CPP_BUILD"
  fi
  log "Configuring C++ build (build/cpp, test count $count)"
  cmake -S "$ROOT" -B "$CPP_BUILD" -G Ninja \
    -DCMAKE_BUILD_TYPE=Release \
    -DSAFETRACK_BUILD_TESTS=ON \
    -DSAFETRACK_BUILD_BENCHMARKS=ON \
    -DSAFETRACK_BUILD_BRIDGE=ON \
    -DPython_EXECUTABLE="$PY" \
    -DSAFETRACK_TEST_COUNT="$count" \
    -DSAFETRACK_TEST_SEED="${SAFETRACK_TEST_SEED:-1}"
}

test_cpp() {
  configure_cpp
  log "Building C++ tests and benchmarks"
  cmake --build "$CPP_BUILD" --parallel
  log "Running C++ tests (ctest)"
  ctest --test-dir "$CPP_BUILD" --output-on-failure --no-tests=error
}

test_consumer() {
  log "Installing to build/prefix"
  rm -rf "$PREFIX" "$CONSUMER_BUILD"
  cmake --install "$CPP_BUILD" --prefix "$PREFIX"
  log "Building downstream consumer project (tests/consumer) against build/prefix"
  cmake -S "$ROOT/tests/consumer" -B "$CONSUMER_BUILD" -G Ninja \
    -DCMAKE_BUILD_TYPE=Release -DCMAKE_PREFIX_PATH="$PREFIX"
  cmake --build "$CONSUMER_BUILD"
  "$CONSUMER_BUILD/consumer"
  log "Running the README's minimal C++ example (examples/minimal.cpp)"
  local out
  out="$("$CONSUMER_BUILD/minimal")"
  printf '%s\n' "$out"
  # The example must run clean: no status line, a positive min h.
  if printf '%s\n' "$out" | grep -q '^t='; then die "examples/minimal.cpp reported a lost guarantee"; fi
  printf '%s\n' "$out" | grep -Eq 'min h over the run = [0-9]+\.[0-9]*[1-9]' \
    || die "examples/minimal.cpp: min h over the run is not positive"
}

test_python() {
  log "Linting Python (ruff)"
  "$VENV/bin/ruff" check python tests/python scripts benchmarks examples docs/conf.py
  log "Running Python tests (pytest)"
  local rc=0
  "$PY" -m pytest -q tests/python || rc=$?
  if [ "$rc" -eq 5 ]; then
    die "pytest collected no tests"
  elif [ "$rc" -ne 0 ]; then
    die "pytest failed (exit code $rc)"
  fi
}

# ------------------------------------------------------ sanitizers, fuzzing ----

# clang-14 with its sanitizer / libFuzzer runtimes, only for these steps (a plain C++ build
# and the Python package need g++ only). Returns 1 when it is missing and cannot be installed.
setup_clang() {
  log "Checking clang-14 and its sanitizer runtimes (${CLANG_PACKAGES[*]})"
  local missing=()
  if command -v dpkg-query >/dev/null 2>&1; then
    for p in "${CLANG_PACKAGES[@]}"; do pkg_installed "$p" || missing+=("$p"); done
  elif ! command -v clang++-14 >/dev/null 2>&1; then
    info "not a dpkg-based system and no clang++-14 on PATH"
    return 1
  fi
  if [ "${#missing[@]}" -gt 0 ]; then
    if [ "$(id -u)" -ne 0 ] && ! command -v sudo >/dev/null 2>&1; then
      info "missing ${missing[*]} and no root / sudo to install them"
      return 1
    fi
    info "installing: ${missing[*]}"
    as_root env DEBIAN_FRONTEND=noninteractive apt-get update
    as_root env DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends "${missing[@]}"
  else
    info "all present"
  fi
  command -v clang++-14 >/dev/null 2>&1
}

# One clang build for both: ASan + UBSan everywhere, libFuzzer's coverage instrumentation
# (fuzzer-no-link) so that the harnesses of tests/fuzz link against the same objects.
# -fno-sanitize=vptr: UBSan's vptr check reports a false positive inside LCM's lcm-cpp.hpp
# (a cast of its subscription objects before they are fully typed; not our code, and the bridge
# does not use those paths beyond subscribe). The allocation counter (malloc interposition) is
# off: ASan owns malloc. .ci/sanitizer-ignorelist.txt lists the third-party functions left
# uninstrumented, each with its reason.
build_sanitized() {
  local flags="-fsanitize=address,undefined,fuzzer-no-link -fno-sanitize=vptr -fno-sanitize-recover=undefined -fsanitize-ignorelist=$ROOT/.ci/sanitizer-ignorelist.txt -fno-omit-frame-pointer -g"
  if [ -f "$SAN_BUILD/CMakeCache.txt" ] && \
     ! grep -q '^CMAKE_GENERATOR:INTERNAL=Ninja$' "$SAN_BUILD/CMakeCache.txt"; then
    rm -rf "$SAN_BUILD"
  fi
  log "Configuring the ASan + UBSan + fuzzer build (build/sanitize, clang-14)"
  cmake -S "$ROOT" -B "$SAN_BUILD" -G Ninja \
    -DCMAKE_BUILD_TYPE=Release \
    -DCMAKE_C_COMPILER=clang-14 -DCMAKE_CXX_COMPILER=clang++-14 \
    -DCMAKE_CXX_FLAGS_RELEASE="-O1" \
    -DCMAKE_CXX_FLAGS="$flags" \
    -DCMAKE_EXE_LINKER_FLAGS="-fsanitize=address,undefined" \
    -DSAFETRACK_BUILD_TESTS=ON -DSAFETRACK_BUILD_BRIDGE=ON -DSAFETRACK_BUILD_FUZZ=ON \
    -DSAFETRACK_BUILD_BENCHMARKS=OFF -DSAFETRACK_BRIDGE_ALLOC_COUNTER=OFF \
    -DPython_EXECUTABLE="$PY" \
    -DSAFETRACK_TEST_COUNT="${SANITIZE_TEST_COUNT:-10000}" \
    -DSAFETRACK_TEST_SEED="${SAFETRACK_TEST_SEED:-1}" >/dev/null
  log "Building (sanitized)"
  cmake --build "$SAN_BUILD" --parallel
}

sanitizer_env() {
  export ASAN_OPTIONS="detect_leaks=1:abort_on_error=1:strict_string_checks=1"
  export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1"
}

run_sanitized_tests() {
  sanitizer_env
  log "Running the C++ tests under ASan + UBSan (ctest, build/sanitize)"
  ctest --test-dir "$SAN_BUILD" --output-on-failure --no-tests=error
}

# Each harness for $1 seconds on a copy of its seed corpus (tests/fuzz/corpus/<harness>; new
# inputs go to build/sanitize/corpus, never into the tree). A crash leaves crash-* there and fails.
run_fuzzers() {
  local seconds="$1"
  sanitizer_env
  local h
  for h in fuzz_controller fuzz_wire fuzz_core; do
    local corpus="$SAN_BUILD/corpus/$h"
    mkdir -p "$corpus"
    cp -n "$ROOT/tests/fuzz/corpus/$h"/* "$corpus"/ 2>/dev/null || true
    log "Fuzzing $h for ${seconds} s"
    (cd "$SAN_BUILD" && "$SAN_BUILD/tests/fuzz/$h" -max_total_time="$seconds" -timeout=10 \
        -rss_limit_mb=2048 -print_final_stats=1 -artifact_prefix="$SAN_BUILD/$h-" "$corpus") \
      2>"$SAN_BUILD/$h.log" || { tail -50 "$SAN_BUILD/$h.log" >&2; die "$h found a failure (log: $SAN_BUILD/$h.log)"; }
    grep -E '^stat::number_of_executed_units|^#[0-9]+.*DONE' "$SAN_BUILD/$h.log" | sed 's/^/    /' || true
  done
}

# In `test`: sanitizers and a short fuzz run, when clang can be had.
test_hardening() {
  if [ "${SAFETRACK_SKIP_SANITIZE:-}" = "1" ]; then
    info "SAFETRACK_SKIP_SANITIZE=1: skipping the sanitizer and fuzz steps"
    return
  fi
  if ! setup_clang; then
    info "clang-14 unavailable: skipping the sanitizer and fuzz steps (CI installs it)"
    return
  fi
  build_sanitized
  run_sanitized_tests
  run_fuzzers "${FUZZ_SECONDS:-20}"
}

build_docs() {
  log "Building the documentation site (Sphinx, warnings are errors) -> build/docs"
  rm -rf "$ROOT/build/docs"
  "$PY" -m sphinx -b html -W --keep-going -q "$ROOT/docs" "$ROOT/build/docs"
  info "open build/docs/index.html"
}

# ------------------------------------------------------------- commands ----

cmd_setup() { setup; log "Setup complete"; }

cmd_run() {
  setup
  log "Reproducing the paper (both presets, three methods, ZOH and continuous) -> out/paper"
  "$VENV/bin/safetrack" reproduce --scenario paper --out out/paper "$@"
}

cmd_test() {
  setup
  test_cpp
  test_consumer
  test_python
  test_hardening
  build_docs
  log "All checks passed"
}

cmd_docs() { setup; build_docs; }


cmd_sanitize() {
  setup
  setup_clang || die "clang-14 (${CLANG_PACKAGES[*]}) is needed and could not be installed"
  build_sanitized
  run_sanitized_tests
  log "Sanitized tests passed"
}

cmd_fuzz() {
  setup
  setup_clang || die "clang-14 (${CLANG_PACKAGES[*]}) is needed and could not be installed"
  build_sanitized
  run_fuzzers "${1:-300}"
  log "Fuzzing found nothing"
}

cmd_bench() {
  setup
  configure_cpp
  log "Building benchmarks"
  cmake --build "$CPP_BUILD" --parallel
  local bench="$CPP_BUILD/benchmarks/safetrack_bench"
  if [ -x "$bench" ]; then
    log "Running C++ benchmarks"
    "$bench" --benchmark_repetitions="${BENCH_REPETITIONS:-3}" \
             --benchmark_report_aggregates_only=true
  else
    info "no C++ benchmark binary ($bench); skipping"
  fi
  if [ -f "$ROOT/benchmarks/bench_python.py" ]; then
    log "Running Python benchmarks"
    "$PY" "$ROOT/benchmarks/bench_python.py"
  else
    info "no benchmarks/bench_python.py; skipping"
  fi
}

usage() {
  echo "usage: bash .ci/dev.sh setup|run|test|bench|docs|sanitize|fuzz [args...]" >&2
  exit 2
}

[ "$#" -ge 1 ] || usage
cmd="$1"; shift
case "$cmd" in
  setup) cmd_setup "$@" ;;
  run)   cmd_run "$@" ;;
  test)  cmd_test "$@" ;;
  bench) cmd_bench "$@" ;;
  sanitize) cmd_sanitize "$@" ;;
  fuzz)  cmd_fuzz "$@" ;;
  docs)  cmd_docs "$@" ;;
  *)     usage ;;
esac
