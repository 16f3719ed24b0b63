#!/usr/bin/env bash
# Fuzzes the prior-program parser, compiler and evaluator with libFuzzer, AddressSanitizer
# and UBSan (clang from Debian; installed here when missing), then merges what it found
# into the kept corpus fuzz/corpus/prior (replayed by prior_test on every CI run).
#   scripts/fuzz.sh [SECONDS] [JOBS]   default: 600 s, 1 job
# A crash leaves its input as build-fuzz/crash-* and the script fails; once fixed, keep the
# input under fuzz/regressions/prior/<what-it-was> (replayed by prior_test, never merged away).
set -euo pipefail
cd "$(dirname "$0")/.."
SECONDS_TO_RUN="${1:-600}"
JOBS="${2:-1}"

if ! command -v clang++ >/dev/null; then
  SUDO=""
  [[ "$(id -u)" -ne 0 ]] && SUDO="sudo"
  $SUDO apt-get update -q
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -q --no-install-recommends clang
fi
cmake -S fuzz -B build-fuzz -G Ninja -DCMAKE_CXX_COMPILER=clang++ -DCMAKE_BUILD_TYPE=RelWithDebInfo >/dev/null
cmake --build build-fuzz

mkdir -p build-fuzz/found
cd build-fuzz
# New inputs go to found/; the kept corpus is read-only input here.
./fuzz_prior found ../fuzz/corpus/prior ../fuzz/regressions/prior -dict=../fuzz/prior.dict -max_len=4096 -timeout=10 \
  -rss_limit_mb=4096 -max_total_time="$SECONDS_TO_RUN" -jobs="$JOBS" -workers="$JOBS" -print_final_stats=1
# Keep a minimal corpus covering everything seen: merge found/ into a fresh copy.
rm -rf merged && mkdir merged
./fuzz_prior -merge=1 merged ../fuzz/corpus/prior found >/dev/null 2>&1
rm -rf ../fuzz/corpus/prior && mv merged ../fuzz/corpus/prior
echo "fuzz: corpus now $(ls ../fuzz/corpus/prior | wc -l) inputs"
