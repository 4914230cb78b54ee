#!/usr/bin/env bash
# Rebuilds the seed corpora in fuzz/corpus/TARGET/ from the project's real files
# (GPS captures, example missions and configs, CTP benchmark instances) and the
# generated seeds (examples/gen_seeds.rs). Run from anywhere; needs ../shared/
# beside the repository for the captures and benchmarks (skipped if absent).
set -euo pipefail
fuzz="$(cd "$(dirname "$0")" && pwd)"
repo="$(dirname "$fuzz")"
shared="$(dirname "$repo")/shared"
c="$fuzz/corpus"
mkdir -p "$c"/{frame_decode,session,nmea,simproto,geojson,ctp,mission,agent_config,fwimage,journal,operator}

# nmea: byte 0 is the chunk size, then ~2 KiB slices of each capture, cut at line ends.
if [ -d "$shared/data/nmea" ]; then
    cp "$shared/data/nmea/COPYING.gpsd" "$c/COPYING.gpsd"
    for log in "$shared"/data/nmea/*.log; do
        base="$(basename "$log" .log)"
        python3 - "$log" "$c/nmea/$base" <<'PY'
import sys
data = open(sys.argv[1], 'rb').read()
out, i, n = sys.argv[2], 0, 0
while i < len(data) and n < 12:
    j = data.find(b'\n', i + 2048)
    j = len(data) if j < 0 else j + 1
    open(f"{out}-{n:02}", 'wb').write(bytes([n * 7 % 64]) + data[i:j])
    i, n = j, n + 1
PY
    done
fi

# ctp: a few small instances and two 20-node ones.
if [ -d "$shared/benchmarks/ctp" ]; then
    for f in small/test00_5 small/test03_8 small/test05_10 small/test07_12 small/test09_19 \
             aaai/test00_20_T aaai/test05_20_T; do
        [ -f "$shared/benchmarks/ctp/$f.graph" ] && cp "$shared/benchmarks/ctp/$f.graph" "$c/ctp/$(basename "$f").graph"
    done
fi

# geojson, mission: the examples (missions name the harness's fixture graphs).
cp "$repo/examples/fig1/fig1.geojson" "$c/geojson/fig1.geojson"
cp "$repo/examples/fig1/fig1.toml" "$c/mission/fig1.toml"
sed 's|graph = "../fig1/fig1.geojson"|graph = "fig1.geojson"|' \
    "$repo/examples/scenarios/bush_mission.toml" > "$c/mission/bush_mission.toml"
cat > "$c/mission/tiny-ctp.toml" <<'TOML'
graph = "tiny.graph"
[planner]
kind = "exact"
rollouts = 1
[[agent]]
id = "a"
speed_mps = 1.0
start = "1"
goal = "4"
TOML

# agent_config: the example config and the smallest accepted one.
cp "$repo/agent_fw/examples/agent.toml" "$c/agent_config/agent.toml"
cat > "$c/agent_config/minimal.toml" <<'TOML'
agent = 2
vehicle = "heavy"
key_file = "k"
nv_path = "nv"
start_node = 3
[datum]
lat = -33.9
lon = 151.2
TOML

cat > "$c/agent_config/every-key.toml" <<'TOML'
agent = 3
vehicle = "other"
key_file = "/etc/outrider/a3.key"
nv_path = "/var/lib/outrider/a3"
start_node = 1
control_period_ms = 100
telemetry_period_ms = 1000
mppi_batch = "light"
[datum]
lat = 0.0
lon = -180.0
[initial_pose]
x = 1.5
y = -2.0
yaw = 3.1
sigma_m = 1.0
yaw_sigma_rad = 0.2
[limits]
max_v = 1.0
max_omega = 1.0
max_accel = 1.0
max_alpha = 1.0
track_width = 0.5
[executor]
goal_radius_m = 2.0
goal_offset_m = 0.0
sense_distance_m = 15.0
max_pose_jump_m = 5.0
[sense]
detour_ratio = 1.5
[nav]
replan_period_ms = 500
stall_timeout_ms = 4000
stall_distance_m = 0.2
attempt_timeout_ms = 60000
no_path_limit = 3
lookahead_m = 2.0
[mppi]
seed = 9
temperature = 0.5
v_std = 0.3
omega_std = 0.4
w_goal = 1.0
w_path = 0.5
w_obstacle = 10.0
[link]
heartbeat_interval_ms = 500
degraded_after_ms = 1500
lost_after_ms = 1500
TOML

# operator: one command a file too.
for w in stop resume abort status help; do printf '%s\n' "$w" > "$c/operator/$w"; done

[ "${SKIP_GEN:-0}" = 1 ] || cargo run --quiet --manifest-path "$fuzz/Cargo.toml" --example gen_seeds
du -sh "$c"; find "$c" -type f | wc -l
