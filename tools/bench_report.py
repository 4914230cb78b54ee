#!/usr/bin/env python3
"""Runs the workspace's benchmarks and writes one markdown table of the
headline figures (issue #16) into BENCHMARKS.md, with the machine and the date.

    tools/bench-report.sh [--quick] [--out BENCHMARKS.md] [--only NAME,...]

Every figure is read from what the benches print or from criterion's
`new/estimates.json` / `new/benchmark.json` under the target directory
(`$CARGO_TARGET_DIR`, else `target/`). A figure that cannot be produced (a
bench missing, a build error, a format the parser does not know, a timeout)
is written as "n/a (reason)": the report never fails on one figure.

`--quick` shortens criterion's warm-up and measurement and uses fewer eval
trials (about 10-15 minutes on a 2-core machine once the benches are built;
the first build takes longer). Python 3 standard library only.
"""

import argparse
import datetime
import glob
import json
import math
import os
import platform
import re
import subprocess
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
STEPS = ["mppi", "demo", "codec", "goodput", "planner", "coordinator", "aaai", "missions"]


def target_dir():
    return os.environ.get("CARGO_TARGET_DIR") or os.path.join(ROOT, "target")


def run(cmd, timeout):
    """Runs `cmd` in the repository; returns (ok, stdout, stderr, why)."""
    sys.stderr.write("bench-report: $ " + " ".join(cmd) + "\n")
    try:
        p = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return False, "", "", f"timed out after {timeout} s"
    except OSError as e:
        return False, "", "", str(e)
    if p.returncode != 0:
        last = (p.stderr.strip().splitlines() or ["?"])[-1][:120]
        return False, p.stdout, p.stderr, f"exit {p.returncode}: {last}"
    return True, p.stdout, p.stderr, ""


def criterion_args(quick):
    if quick:
        return ["--warm-up-time", "0.5", "--measurement-time", "1.5"]
    return ["--warm-up-time", "1", "--measurement-time", "3"]


def criterion_results(since):
    """full_id -> (mean ns, stderr ns, throughput elements or None), for the
    criterion results written after `since` (epoch seconds)."""
    out = {}
    pattern = os.path.join(target_dir(), "criterion", "**", "new", "benchmark.json")
    for bpath in glob.glob(pattern, recursive=True):
        epath = os.path.join(os.path.dirname(bpath), "estimates.json")
        try:
            if os.path.getmtime(epath) < since:
                continue
            with open(bpath) as f:
                b = json.load(f)
            with open(epath) as f:
                e = json.load(f)
            mean = e["mean"]["point_estimate"]
            se = e["mean"].get("standard_error", float("nan"))
            thr = b.get("throughput") or {}
            elems = thr.get("Elements") if isinstance(thr, dict) else None
            out[b.get("full_id") or b.get("title")] = (mean, se, elems)
        except (OSError, KeyError, ValueError, TypeError):
            continue
    return out


def fmt_time(ns):
    if ns is None or not math.isfinite(ns):
        return "n/a"
    for unit, scale in (("s", 1e9), ("ms", 1e6), ("µs", 1e3)):
        if ns >= scale:
            return f"{ns / scale:.3g} {unit}"
    return f"{ns:.3g} ns"


def na(why):
    return f"n/a ({why})"


class Report:
    def __init__(self):
        self.rows = []  # (area, figure, value, source)

    def add(self, area, figure, value, source):
        self.rows.append((area, figure, value, source))

    def criterion(self, area, results, ids, source, why_missing, with_rate=False):
        found = False
        for full_id in ids:
            if full_id not in results:
                continue
            found = True
            mean, se, elems = results[full_id]
            value = fmt_time(mean)
            if math.isfinite(se):
                value += f" ± {fmt_time(se)}"
            if with_rate and elems:
                value += f"; {elems} iterations, {elems / (mean * 1e-9):,.0f} iterations/s"
            self.add(area, full_id, value, source)
        return found


def bench(report, area, package, name, quick, filt, timeout, since_ids, with_rate=False):
    """Runs one criterion bench; adds a row per id (or the reason it failed).
    `since_ids(results)` picks the ids to report."""
    cmd = ["cargo", "bench", "-p", package, "--bench", name, "--"] + criterion_args(quick)
    if filt:
        cmd.append(filt)
    start = time.time()
    ok, out, err, why = run(cmd, timeout)
    results = criterion_results(start)
    ids = since_ids(results)
    source = f"`cargo bench -p {package} --bench {name}`"
    if not report.criterion(area, results, ids, source, why, with_rate):
        report.add(area, f"{name} bench", na(why or "no criterion results found"), source)
    return ok, out, err


def step_mppi(report, quick):
    bench(report, "MPPI", "agent_fw", "mppi", quick, "mppi_update", 1800,
          lambda r: sorted((k for k in r if "mppi_update" in k),
                           key=lambda k: int(re.search(r"_(\d+)x", k).group(1))
                           if re.search(r"_(\d+)x", k) else 0))


def step_demo(report, quick):
    out_dir = os.path.join(target_dir(), "bench-report-demo")
    cmd = ["cargo", "run", "--release", "-p", "hil_sim", "--", "demo", "--out", out_dir]
    ok, out, err, why = run(cmd, 1800)
    source = "`cargo run --release -p hil_sim -- demo`"
    found = False
    for m in re.finditer(r"^\s*(\S+): makespan (.+?) in ([\d.]+) s wall \((\d+)x real time\)",
                         err, re.M):
        found = True
        report.add("simulator", f"fig1 demo, {m.group(1)}",
                   f"{m.group(4)}x real time ({m.group(3)} s wall, makespan {m.group(2)})", source)
    if not found:
        # The files the demo writes, if the log format changed.
        try:
            with open(os.path.join(out_dir, "timing.json")) as f:
                timing = json.load(f)
            with open(os.path.join(out_dir, "report.json")) as f:
                rep = json.load(f)
            runs = {r.get("planner"): r for r in rep.get("runs", [])}
            for t in timing if isinstance(timing, list) else timing.get("runs", []):
                sim = runs.get(t.get("planner"), {}).get("sim_time_s")
                if sim and t.get("wall_s"):
                    found = True
                    report.add("simulator", f"fig1 demo, {t['planner']}",
                               f"{sim / t['wall_s']:.0f}x real time ({t['wall_s']:.1f} s wall)",
                               source)
        except (OSError, ValueError, KeyError, TypeError, AttributeError):
            pass
    if not found:
        report.add("simulator", "fig1 demo speed", na(why or "no speed line in the output"), source)


def step_codec(report, quick):
    ok, out, err = bench(report, "frame", "shared_msgs", "codec", quick, None, 1800,
                         lambda r: sorted(k for k in r if k.startswith(("encode_seal", "open_decode"))))
    source = "`cargo bench -p shared_msgs --bench codec` (stderr)"
    m = re.search(r"per data frame: header .*?= (\d+)\.\.=(\d+) B", err + out)
    if m:
        report.add("frame", "overhead per authenticated data frame",
                   f"{m.group(1)}..{m.group(2)} B", source)
        for row in re.finditer(r"^(MacroAction|Telemetry|MacroResult)\s+(\d+)\s+(\d+)\s+(\d+)\s+(\d+)\s+(\d+)",
                               err + out, re.M):
            report.add("frame", f"{row.group(1)} on the wire (payload {row.group(2)} B)",
                       f"{row.group(3)} B, {row.group(5)} B with acks", source)
        return
    m = re.search(r"per-frame overhead (\d+) B", err + out)
    if m:
        report.add("frame", "overhead per authenticated frame", f"{m.group(1)} B", source)
        return
    # Fall back to the constants of the source.
    try:
        with open(os.path.join(ROOT, "shared_msgs/src/frame/codec.rs")) as f:
            text = f.read()
        if re.search(r"pub const FRAME_OVERHEAD", text):
            report.add("frame", "overhead per authenticated frame",
                       na("the codec bench printed no overhead line; see FRAME_OVERHEAD"), source)
            return
    except OSError:
        pass
    report.add("frame", "overhead per authenticated frame", na("not found"), source)


def step_goodput(report, quick):
    ok, out, err = bench(report, "link", "shared_msgs", "goodput", quick, None, 1800,
                         lambda r: sorted(k for k in r if k.startswith("simulate_")))
    # The goodput rows of the first table printed (the default window).
    source = "`cargo bench -p shared_msgs --bench goodput` (table)"
    head = re.search(r"^(window \d+)", out, re.M)
    rows = []
    # Columns: loss, B/s, vs loss-free, vs limit, vs line rate, retransmits,
    # spurious (the table since compact frames); older tables lack "vs limit".
    with_limit = "vs limit" in out
    for line in out.splitlines():
        if line.startswith("window") and rows:
            break
        m = re.match(r"^\s*(\d+)%\s+(\d+)\s+([\d.]+)\s+([\d.]+)(?:\s+([\d.]+)\s+([\d.]+)\s+([\d.]+))?", line)
        if m:
            rows.append(m)
    baud = re.search(r"(\d+) baud", out)
    for m in rows:
        if with_limit and m.group(5):
            value = (f"{m.group(2)} B/s ({float(m.group(4)):.3f} of the limit (1 - p) x loss-free, "
                     f"{float(m.group(5)):.3f} of line rate; {m.group(7)} spurious retransmits)")
        else:
            value = (f"{m.group(2)} B/s ({float(m.group(3)):.3f} of loss-free, "
                     f"{float(m.group(4)):.3f} of line rate)")
        report.add("link", f"reliable goodput, loss {m.group(1)} %"
                   + (f", {baud.group(1)} baud" if baud else "")
                   + (f", {head.group(1)}" if head else ""), value, source)
    if not rows:
        report.add("link", "reliable goodput", na("no goodput table in the output"), source)


def step_planner(report, quick):
    bench(report, "planner", "base_core", "planner", quick, None, 3600,
          lambda r: sorted(k for k in r if k.split("/")[0] in
                           ("target", "ctp", "agents_50_nodes", "nodes_2_agents",
                            "unknown_50_nodes_2_agents")),
          with_rate=True)


def step_coordinator(report, quick):
    bench(report, "coordinator", "base_daemon", "coordinator", quick, None, 1800,
          lambda r: sorted(k for k in r if k.startswith(("coordinator_", "journal_"))))


def eval_json(args, timeout):
    cmd = ["cargo", "run", "--release", "-q", "-p", "base_daemon", "--", "eval", "--json"] + args
    ok, out, err, why = run(cmd, timeout)
    if not ok:
        return None, why
    try:
        return json.loads(out), ""
    except ValueError as e:
        return None, f"bad JSON: {e}"


def ctp_dir():
    for d in (os.environ.get("OUTRIDER_CTP_DIR"),
              os.path.join(ROOT, "..", "shared", "benchmarks", "ctp"),
              "/work/shared/benchmarks/ctp"):
        if d and os.path.isdir(d):
            return d
    return None


def aaai_sum(extra, trials, timeout):
    """(sum of collab's mean makespans over aaai/test0K_20_T, its standard
    error, mean plan ms) or (None, why)."""
    d = ctp_dir()
    if not d:
        return None, "no CTP benchmark directory (set OUTRIDER_CTP_DIR)"
    total, var, plan_ms = 0.0, 0.0, []
    for k in range(10):
        path = os.path.join(d, "aaai", f"test0{k}_20_T.graph")
        r, why = eval_json(["--ctp", path, "--planners", "collab", "--trials", str(trials),
                            "--seed", "7"] + extra, timeout)
        if r is None:
            return None, f"test0{k}: {why}"
        try:
            p = next(p for p in r["planners"] if p["name"] == "collab")
            total += p["mean_makespan"]
            se = p.get("stderr_makespan", p.get("stderr"))
            if se is not None:
                var += se * se
            if p.get("mean_plan_ms") is not None:
                plan_ms.append(p["mean_plan_ms"])
        except (KeyError, StopIteration, TypeError) as e:
            return None, f"test0{k}: unexpected report ({e})"
    se = f" ± {math.sqrt(var):.1f}" if var > 0 else ""
    ms = f", mean plan {sum(plan_ms) / len(plan_ms):.1f} ms" if plan_ms else ""
    return f"{total:.1f}{se} ({trials} weathers each{ms})", ""


def step_aaai(report, quick):
    trials = 100 if quick else 1000
    source = ("`base_daemon eval --ctp aaai/test0K_20_T.graph --planners collab "
              f"--trials {trials} --seed 7`, K = 0..9")
    value, why = aaai_sum([], trials, 3600)
    report.add("planner", "aaai/ 20-node sum, default budget (64 rollouts, 200 ms); UCTO 1553.6",
               value or na(why), source)
    # A time-bound search: 256 rollouts (4x the default, the budget that
    # beats UCTO without a cap) under the default 200 ms cap, which cuts
    # most decisions short, so a faster inner loop buys more iterations.
    # Depends on the machine and its load (one thread, so cores do not count).
    t_trials = 30 if quick else 200
    value, why = aaai_sum(["--rollouts", "256", "--threads", "1"], t_trials, 3600)
    report.add("planner", "aaai/ 20-node sum, 256 rollouts under the default 200 ms cap "
               "(time-bound, 1 thread)", value or na(why),
               f"same, `--rollouts 256 --threads 1 --trials {t_trials}`")


def step_missions(report, quick):
    trials = 300 if quick else 1000
    for mission in ("examples/fig1/fig1.toml",):
        source = f"`base_daemon eval --mission {mission} --planners collab,baseline --trials {trials} --seed 1`"
        r, why = eval_json(["--mission", mission, "--planners", "collab,baseline",
                            "--trials", str(trials), "--seed", "1"], 1800)
        if r is None:
            report.add("planner", f"eval {mission}", na(why), source)
            continue
        for p in r.get("planners", []):
            se = p.get("stderr_makespan", p.get("stderr"))
            report.add("planner", f"eval {os.path.basename(mission)}, {p.get('name')} mean makespan",
                       f"{p.get('mean_makespan', float('nan')):.2f}"
                       + (f" ± {se:.2f} s" if se is not None else " s"), source)


def machine():
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            m = re.search(r"^model name\s*:\s*(.+)$", f.read(), re.M)
            if m:
                cpu = m.group(1).strip()
    except OSError:
        pass
    rustc = subprocess.run(["rustc", "-V"], capture_output=True, text=True).stdout.strip()
    rev = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT,
                         capture_output=True, text=True).stdout.strip()
    branch = subprocess.run(["git", "rev-parse", "--abbrev-ref", "HEAD"], cwd=ROOT,
                            capture_output=True, text=True).stdout.strip()
    try:
        load = " / ".join(f"{x:.2f}" for x in os.getloadavg())
    except OSError:
        load = "?"
    return (f"{cpu}, {os.cpu_count()} cores, {platform.system()} {platform.release()}; "
            f"{rustc}; commit {rev} ({branch}); load average at start {load}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="fewer samples and trials")
    ap.add_argument("--out", default=os.path.join(ROOT, "BENCHMARKS.md"))
    ap.add_argument("--only", default="", help="comma-separated steps: " + ",".join(STEPS))
    args = ap.parse_args()
    steps = [s for s in args.only.split(",") if s] or STEPS
    unknown = [s for s in steps if s not in STEPS]
    if unknown:
        ap.error(f"unknown steps {unknown}; known: {STEPS}")
    started = datetime.datetime.now(datetime.timezone.utc)
    host = machine()
    report = Report()
    for k, s in enumerate(steps):
        t0 = time.time()
        try:
            globals()[f"step_{s}"](report, args.quick)
        except Exception as e:  # one figure never fails the report
            report.add(s, s, na(f"report script error: {e!r}"), "")
        sys.stderr.write(f"bench-report: {s} took {time.time() - t0:.0f} s\n")
        # Written after every step, so an interrupted run keeps what it has.
        pending = steps[k + 1:]
        text = render(report, args.quick, started, host, pending)
        with open(args.out, "w") as f:
            f.write(text)
    sys.stdout.write(text)


def render(report, quick, started, host, pending):
    minutes = (datetime.datetime.now(datetime.timezone.utc) - started).total_seconds() / 60
    lines = [
        "# Benchmarks",
        "",
        "Written by `tools/bench-report.sh"
        + (" --quick" if quick else "")
        + "` (README.md, \"Benchmarks\"); rerun it after a change that moves a figure.",
        "",
        f"- date: {started.strftime('%Y-%m-%d %H:%M UTC')} ({minutes:.0f} min"
        + (", quick mode" if quick else "") + ")",
        f"- machine: {host}",
        "- times are criterion means ± their standard error; on a shared machine "
        "they move with the load, instruction counts (valgrind) do not",
    ]
    if pending:
        lines.append(f"- not run (yet): {', '.join(pending)}")
    lines += [
        "",
        "| area | figure | value | source |",
        "| --- | --- | --- | --- |",
    ]
    for area, fig, value, source in report.rows:
        lines.append(f"| {area} | {fig} | {value} | {source} |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    main()
