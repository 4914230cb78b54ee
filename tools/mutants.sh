#!/usr/bin/env bash
# Mutation testing of the cores (issue #18): cargo-mutants mutates one module
# at a time and runs the tests that guard it; a mutant the tests do not catch
# is a behaviour nobody checks. Too slow for CI on 2 cores (every mutant is a
# build and a test run): run it by hand, e.g. overnight.
#
#   tools/mutants.sh                 # every module below
#   tools/mutants.sh sense journal   # some of them
#   SHARD=1/4 tools/mutants.sh executor   # a quarter of the mutants (round robin)
#
# Needs `cargo install cargo-mutants` (v27). Writes mutants.out/<module>/ and
# prints, per module, caught / missed / timeout / unviable and the score
# caught / (caught + missed + timeout); the missed mutants are listed in
# mutants.out/<module>/mutants.out/missed.txt.
set -euo pipefail
cd "$(dirname "$0")/.."

# module | package whose code is mutated | files | test package | cargo test args
MODULES=(
  "frame|shared_msgs|shared_msgs/src/frame/**|shared_msgs|"
  "session|shared_msgs|shared_msgs/src/session/**|shared_msgs|"
  "executor|agent_fw|agent_fw/src/executor/**|agent_fw|--test it --lib"
  "sense|agent_fw|agent_fw/src/nav/sense.rs|agent_fw|--test it --lib"
  # The coordinator's and the journal's tests live in base_daemon's `it`
  # binary beside the process tests; these filters keep the in-process ones
  # (the coordinator's skips the daemon-process tests `journal` also matches:
  # they took 25 of its 26 s).
  "coordinator|base_core|base_daemon/core/src/coordinator/**|base_daemon|--test it -- coordinator journal station planner_sim monitor --skip run_journal:: --skip run_serial:: --skip record::"
  "journal|base_core|base_daemon/core/src/journal.rs|base_daemon|--test it -- journal coordinator_replay"
)

command -v cargo-mutants >/dev/null || {
  echo "mutants.sh: cargo-mutants is not installed (cargo install cargo-mutants --locked)" >&2
  exit 2
}

want=("$@")
selected() {
  [ ${#want[@]} -eq 0 ] && return 0
  local m
  for m in "${want[@]}"; do [ "$m" = "$1" ] && return 0; done
  return 1
}
for m in "${want[@]}"; do
  printf '%s\n' "${MODULES[@]}" | cut -d'|' -f1 | grep -qx "$m" || {
    echo "mutants.sh: unknown module \`$m\` (known: $(printf '%s\n' "${MODULES[@]}" | cut -d'|' -f1 | tr '\n' ' '))" >&2
    exit 2
  }
done

summary=()
for row in "${MODULES[@]}"; do
  IFS='|' read -r name pkg files tpkg targs <<<"$row"
  selected "$name" || continue
  out="mutants.out/$name"
  mkdir -p "$out"
  echo "== $name: mutating $files, testing $tpkg ${targs:-(all its tests)}" >&2
  shard=()
  [ -n "${SHARD:-}" ] && shard=(--shard "$SHARD" --sharding round-robin)
  # cargo-mutants runs its unmutated baseline with the mutated package's own
  # tests; when they live in another package, skip it (the suite passes on
  # main) and give the timeouts by hand (MUTANTS_TIMEOUT: the test timeout,
  # s; the coordinator's filtered suite takes under a second, and a mutant
  # that loops forever costs the whole timeout).
  [ "$tpkg" != "$pkg" ] && shard+=(--baseline skip --timeout "${MUTANTS_TIMEOUT:-600}" --build-timeout 1200)
  # shellcheck disable=SC2086
  cargo mutants --no-shuffle -j "${JOBS:-1}" -p "$pkg" -f "$files" --test-package "$tpkg" \
    --output "$out" "${shard[@]}" -- $targs || true # exit 2: mutants missed, reported below
  o="$out/mutants.out"
  count() { [ -f "$o/$1.txt" ] && wc -l <"$o/$1.txt" || echo 0; }
  c=$(count caught) m=$(count missed) t=$(count timeout) u=$(count unviable)
  tested=$((c + m + t))
  score=$([ "$tested" -gt 0 ] && awk "BEGIN{printf \"%.1f%%\", 100*$c/$tested}" || echo n/a)
  summary+=("$(printf '%-12s caught %4d  missed %4d  timeout %3d  unviable %4d  score %s' \
    "$name" "$c" "$m" "$t" "$u" "$score")")
done
echo
printf '%s\n' "${summary[@]}"
