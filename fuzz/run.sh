#!/usr/bin/env bash
# Usage: fuzz/run.sh [SECONDS] [TARGET...]
#
# Builds every fuzz target (`cargo fuzz build -s none --release`, the only mode
# a stable toolchain supports) and runs each named target (default: all) for
# SECONDS (default 60) under `nice`, starting from corpus/TARGET/ and
# regressions/TARGET/, with dicts/TARGET.dict if there is one. New corpus
# entries go to target/fuzz-work/TARGET/ (not the committed corpus); crashes
# go to artifacts/TARGET/. Prints, per target,
# the executions (libFuzzer's stat::number_of_executed_units) and the outcome;
# exits non-zero if any target crashed, hung or ran out of memory.
set -uo pipefail
fuzz="$(cd "$(dirname "$0")" && pwd)"
cd "$fuzz/.."
secs="${1:-60}"
shift || true
if [ $# -gt 0 ]; then
    targets=("$@")
else
    mapfile -t targets < <(sed -n 's/^name = "\(.*\)"$/\1/p' "$fuzz/Cargo.toml" | grep -v '^outrider-fuzz$')
fi

nice -n 10 cargo fuzz build -s none --release --features libfuzzer || exit 2
bin="$fuzz/target/$(rustc -vV | sed -n 's/^host: //p')/release"

failed=0
printf '%-14s %12s %10s  %s\n' target executions exec/s result
for t in "${targets[@]}"; do
    work="$fuzz/target/fuzz-work/$t"
    mkdir -p "$work" "$fuzz/artifacts/$t" "$fuzz/corpus/$t" "$fuzz/regressions/$t"
    log="$fuzz/target/fuzz-work/$t.log"
    dict=()
    [ -f "$fuzz/dicts/$t.dict" ] && dict=(-dict="$fuzz/dicts/$t.dict")
    nice -n 10 "$bin/$t" "$work" "$fuzz/corpus/$t" "$fuzz/regressions/$t" "${dict[@]}" \
        -max_total_time="$secs" -timeout=10 -rss_limit_mb=2048 -print_final_stats=1 \
        -artifact_prefix="$fuzz/artifacts/$t/" >"$log" 2>&1
    rc=$?
    execs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -1)
    execs=${execs:-0}
    if [ $rc -eq 0 ]; then
        result=ok
    else
        failed=1
        artifact=$(sed -n 's/.*Test unit written to \(.*\)$/\1/p' "$log" | tail -1)
        cause=$(grep -m1 -E "panicked at|ERROR: libFuzzer|SUMMARY" "$log" || true)
        result="CRASH (exit $rc) ${artifact:-see $log}: $cause"
    fi
    printf '%-14s %12s %10s  %s\n' "$t" "$execs" "$((execs / (secs > 0 ? secs : 1)))" "$result"
done
exit $failed
