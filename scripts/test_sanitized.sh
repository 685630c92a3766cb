#!/usr/bin/env bash
# The whole test suite again, built with AddressSanitizer (LeakSanitizer included) and UBSan, in
# build-asan/ (RelWithDebInfo: -O2 -g; CUDA off). Any sanitizer report fails the run. Run
# scripts/setup.sh first (scripts/test.sh does, then calls this).
#   scripts/test_sanitized.sh            (jobs: QBVH16_JOBS, default nproc)
set -euo pipefail
cd "$(dirname "$0")/.."
root=$PWD
jobs=${QBVH16_JOBS:-$(nproc)}
build=build-asan

# Reports go to files as well as aborting the process: the tests run the qbvh16 program with its
# stderr captured, and a crash's exit code alone could pass for an expected failure (validate
# exits 1 for "invalid"). exitcode=86 keeps a report apart from every exit code the program uses.
logs=$root/$build/sanitizer-logs
common="halt_on_error=1:exitcode=86:print_stacktrace=1:log_path=$logs/report"
export ASAN_OPTIONS="$common:detect_leaks=1:check_initialization_order=1:detect_stack_use_after_return=1"
export UBSAN_OPTIONS="$common"
export LSAN_OPTIONS="suppressions=$root/scripts/lsan.supp:print_suppressions=0"

show_reports() {
  compgen -G "$logs/report*" >/dev/null || return 1
  echo "test_sanitized: sanitizer reports:" >&2
  for f in "$logs"/report*; do echo "=== $f" >&2; cat "$f" >&2; done
}

cmake -S . -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DQBVH16_SANITIZE=ON -DQBVH16_CUDA=OFF >/dev/null
# The build already runs the test programs (gtest_discover_tests lists their tests).
rm -rf "$logs" && mkdir -p "$logs"
if ! cmake --build "$build" -j "$jobs"; then
  show_reports || true
  echo "test_sanitized: build FAILED" >&2
  exit 1
fi
show_reports && { echo "test_sanitized: FAILED (reports while listing tests)" >&2; exit 1; }

rm -rf "$logs" && mkdir -p "$logs"
# Excluded, for structural reasons only:
#  - fuzz_loader_brief, fuzz_import_brief: fuzz/run_fuzz.sh and fuzz/run_fuzz_import.sh build
#    their own clang++ libFuzzer binaries, already with -fsanitize=address,undefined, into the
#    shared build-fuzz/ folder: nothing of build-asan is run, so the normal pass already covers
#    them, and a second run beside the normal pass's would clobber build-fuzz/.
#  - install_and_consume: it builds an outside app with plain c++ (and pkg-config) against the
#    installed libqbvh16_runtime_cpu.a; a sanitized archive does not link into an unsanitized
#    app (the installed package does not carry -fsanitize). The normal pass covers it.
#  - c_shared_ctypes: it loads libqbvh16.so into an unsanitized Python with ctypes; a sanitized
#    shared library cannot be loaded there (ASan's runtime must come first in the process). The
#    normal pass covers it.
status=0
ctest --test-dir "$build" --output-on-failure -j "$jobs" \
  -E '^(fuzz_loader_brief|fuzz_import_brief|install_and_consume|c_shared_ctypes)$' || status=$?

show_reports && status=1
if [ "$status" -ne 0 ]; then
  echo "test_sanitized: FAILED" >&2
  exit "$status"
fi
echo "test_sanitized: all tests pass under ASan+UBSan, no sanitizer reports"
