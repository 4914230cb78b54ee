#!/bin/sh
# Runs the benchmarks and writes BENCHMARKS.md (see tools/bench_report.py).
#   tools/bench-report.sh [--quick] [--out FILE] [--only mppi,demo,codec,goodput,planner,coordinator,aaai,missions]
exec python3 "$(dirname "$0")/bench_report.py" "$@"
