#!/usr/bin/env bash
# Set up, build and run the whole test suite; then all of it again under AddressSanitizer and
# UBSan in build-asan/ (scripts/test_sanitized.sh). Either pass failing fails this.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
scripts/build.sh
ctest --test-dir build --output-on-failure -j "$(nproc)"
scripts/test_sanitized.sh
