#!/usr/bin/env python3
"""Scenario tests of the whole system (label: hil): run coharvest_launch with the real
coharvest_sim, both coharvest_arm processes and coharvest_coordinator, inject a fault where a
scenario asks for one, then check the run directory's report.json, the coordinator's journal
and that no child outlived the launcher. Python 3 standard library only; run it inside
test/integration/transport/run_isolated.sh (the children open DDS participants).

    run_scenario.py --launch BIN --source-dir DIR --work-dir DIR SCENARIO

orchard_row_seedN runs sim/scenes/orchard_row.yaml with tree seed N; its sim-time bound is
--timeout-s.
"""

import argparse
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import threading
import time

# orchard_row (issue 8) on two trees: the scene's own seed and one more.
ORCHARD_ROW_SEEDS = (11, 12)
SCENARIOS = ("paper_two_apples", "bad_scene", "missing_model", "kill_coordinator", "kill_grasp_arm",
             "camera_faults") + tuple(
    f"orchard_row_seed{seed}" for seed in ORCHARD_ROW_SEEDS)
# Share of the reachable apples (ground truth) that must end in the bin.
ORCHARD_ROW_MIN_PICK_RATE = 0.90


class Failure(Exception):
    pass


def check(condition, message):
    if not condition:
        raise Failure(message)


class Launch:
    """coharvest_launch as a child: its stdout is read line by line (pids, progress)."""

    def __init__(self, argv, log_path):
        self.argv = argv
        self.lines = []
        self.pids = {}  # child name -> every pid it had
        self._lock = threading.Lock()
        self._log = open(log_path, "w", encoding="utf-8")
        print("+ " + " ".join(argv), flush=True)
        self.process = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, bufsize=1)
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self):
        pattern = re.compile(r"(?:started|restarted) (\w+) pid (\d+)")
        for line in self.process.stdout:
            self._log.write(line)
            self._log.flush()
            match = pattern.search(line)
            with self._lock:
                self.lines.append(line.rstrip("\n"))
                if match:
                    self.pids.setdefault(match.group(1), []).append(int(match.group(2)))

    def pid(self, name):
        with self._lock:
            return self.pids.get(name, [None])[-1]

    def text(self):
        with self._lock:
            return "\n".join(self.lines)

    def wait(self, timeout_s):
        try:
            code = self.process.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            # The launcher's own timeouts failed: end it (its children die with it) and say so.
            self.process.send_signal(signal.SIGINT)
            try:
                self.process.wait(timeout=30)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()
            raise Failure(f"coharvest_launch did not end within {timeout_s:.0f} s wall")
        self._reader.join(timeout=10)
        self._log.close()
        return code


def wait_for(what, predicate, launch, timeout_s, poll_s=0.2):
    """Waits until predicate() holds; fails when the launcher ended first or after timeout_s."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return
        if launch.process.poll() is not None:
            raise Failure(f"coharvest_launch ended (exit {launch.process.returncode}) before {what}")
        time.sleep(poll_s)
    raise Failure(f"no {what} within {timeout_s:.0f} s wall")


def alive(pid):
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    # A zombie is not a running orphan, but nothing here should leave one either.
    try:
        with open(f"/proc/{pid}/stat", encoding="utf-8") as stat:
            return stat.read().split(")")[-1].split()[0] != "Z"
    except OSError:
        return False


def check_no_orphans(launch):
    left = [f"{name} pid {pid}" for name, pids in launch.pids.items() for pid in pids if alive(pid)]
    check(not left, "children outlived coharvest_launch: " + ", ".join(left))


def read_report(run_dir):
    path = os.path.join(run_dir, "report.json")
    check(os.path.exists(path), f"{path} was not written")
    with open(path, encoding="utf-8") as f:
        return json.load(f)


def journal_records(run_dir):
    """Payloads of the coordinator's journal, in order ('<seq> <crc32> <payload>' lines)."""
    path = os.path.join(run_dir, "coordinator.journal")
    check(os.path.exists(path), f"{path} was not written")
    records = []
    with open(path, encoding="utf-8", errors="replace") as f:
        for line in f:
            parts = line.rstrip("\n").split(" ", 2)
            if len(parts) == 3:
                records.append(parts[2].split())
    return records


def check_nothing_repicked(run_dir):
    """No apple node recorded picked is approached again, nor recorded picked twice."""
    picked = set()
    for fields in journal_records(run_dir):
        if fields[0] == "picked":
            check(fields[1] not in picked, f"apple node {fields[1]} recorded picked twice")
            picked.add(fields[1])
        elif fields[0] == "cmd" and len(fields) >= 5 and fields[2] == "grasp" and fields[3] == "approach_and_grasp":
            check(fields[4] not in picked, f"apple node {fields[4]} approached again after it was picked")
    return picked


def check_harvested(report, expect_restarts=None):
    summary = {k: report.get(k) for k in ("exit_reason", "apples_total", "apples_reachable", "apples_picked",
                                          "apples_dropped", "false_picks", "picks_via_search_path", "collisions",
                                          "restarts", "crashes", "detection_precision",
                                          "detection_recall_of_reachable", "localization_error_p90_m")}
    print("report: " + json.dumps(summary), flush=True)
    check(report.get("exit_reason") == "finished", f"exit_reason is {report.get('exit_reason')!r}, not 'finished'")
    check(report.get("apples_total") == 2, f"apples_total {report.get('apples_total')} (the scene has 2)")
    check(report.get("apples_picked") == 2, f"apples in the bin: {report.get('apples_picked')} of 2")
    check(report.get("apples_dropped") == 0, f"{report.get('apples_dropped')} apple(s) dropped")
    check(report.get("false_picks") == 0, f"{report.get('false_picks')} false pick(s)")
    check((report.get("picks_via_search_path") or 0) >= 1,
          "apple B was not picked via the Search arm's path (picks_via_search_path "
          f"{report.get('picks_via_search_path')})")
    for key in ("detection_precision", "detection_recall_of_reachable", "localization_error_p50_m",
                "perception_latency_sim_s", "fsm_state_durations_sim_s", "camera_snapshots"):
        check(key in report, f"report.json lacks {key}")
    if expect_restarts is not None:
        for name, count in expect_restarts.items():
            got = (report.get("restarts") or {}).get(name)
            check(got == count, f"restarts of {name}: {got}, expected {count}")


def launch_argv(args, run_dir, extra):
    return [args.launch, "--scene", args.scene, "--report", run_dir, "--timeout-s", str(args.timeout_s),
            "--wall-timeout-s", str(args.wall_timeout_s), "--rtf", str(args.rtf), "--grace-s", "3"] + extra


def scenario_paper_two_apples(args, run_dir):
    launch = Launch(launch_argv(args, run_dir, ["--camera-snapshots", "4"]), os.path.join(args.work_dir, "launch.out"))
    code = launch.wait(args.wall_timeout_s + 120)
    check_no_orphans(launch)
    report = read_report(run_dir)
    check_harvested(report)
    check(code == 0, f"coharvest_launch exit code {code}, expected 0")
    check_nothing_repicked(run_dir)
    check(os.path.exists(os.path.join(run_dir, "report.html")), "report.html was not written")


def scenario_camera_faults(args, run_dir):
    """30 % of camera frames dropped and the depth of every apple holed in every frame: the
    masked-depth localizer has no depth on the target, so only its pinhole fallback (box size and
    nominal diameter) can place the apples, and the harvest must still succeed."""
    faults = ["--sim-arg=--drop-frames", "--sim-arg", "0.3", "--sim-arg=--depth-holes-on-apples", "--sim-arg", "1"]
    launch = Launch(launch_argv(args, run_dir, ["--camera-snapshots", "0"] + faults),
                    os.path.join(args.work_dir, "launch.out"))
    code = launch.wait(args.wall_timeout_s + 120)
    check_no_orphans(launch)
    with open(os.path.join(run_dir, "logs", "sim.log"), encoding="utf-8", errors="replace") as f:
        sim_log = f.read()
    dropped = [int(n) for n in re.findall(r"(\d+) dropped", sim_log)]
    holes = [int(n) for n in re.findall(r"(\d+) apple depth holes", sim_log)]
    check(dropped and max(dropped) > 0, "the simulator dropped no camera frame: the fault was not injected")
    check(holes and max(holes) > 0, "the simulator punched no depth hole: the fault was not injected")
    report = read_report(run_dir)
    # B via the Search arm's path too: with the depth holed in both cameras the Search arm's blue
    # node for B is a pinhole placement, which the graph associates along its camera ray by the
    # pinhole range's uncertainty (AppleGraphConfig.pinhole_range_share). Before that, fresh-clone
    # CI at e146964 saw the Grasp arm place B 5.3 cm from it, beyond the 5 cm association: a
    # second node, picked but not counted as via the path.
    check_harvested(report)
    check(code == 0, f"coharvest_launch exit code {code}, expected 0")
    check_nothing_repicked(run_dir)


def scenario_bad_scene(args, run_dir):
    bad = os.path.join(args.work_dir, "broken_scene.yaml")
    with open(bad, "w", encoding="utf-8") as f:
        f.write("name: broken\napples:\n  - {position: [0.1, 0.2], diameter_m: -1}\n")
    argv = launch_argv(args, run_dir, [])
    argv[argv.index("--scene") + 1] = bad
    launch = Launch(argv, os.path.join(args.work_dir, "launch.out"))
    code = launch.wait(120)
    text = launch.text()
    print(text, flush=True)
    check(code == 2, f"exit code {code} for a broken scene, expected 2")
    check("broken_scene.yaml" in text, "the error does not name the scene file")
    check(not launch.pids, "children were started for a broken scene: " + str(launch.pids))
    check_no_orphans(launch)


def scenario_missing_model(args, run_dir):
    config_dir = os.path.join(args.work_dir, "config")
    shutil.rmtree(config_dir, ignore_errors=True)
    shutil.copytree(os.path.join(args.source_dir, "deploy", "config"), config_dir)
    missing = "models/yolo/no_such_model.cfg"
    path = os.path.join(config_dir, "grasp_arm.yaml")
    with open(path, encoding="utf-8") as f:
        text = f.read()
    changed = re.sub(r"(\n\s*model:\s*)\S+", r"\g<1>" + missing, text, count=1)
    check(changed != text, f"no 'model:' line in {path} to break")
    with open(path, "w", encoding="utf-8") as f:
        f.write(changed)
    launch = Launch(launch_argv(args, run_dir, ["--config-dir", config_dir]), os.path.join(args.work_dir, "launch.out"))
    code = launch.wait(300)
    text = launch.text()
    print(text, flush=True)
    check_no_orphans(launch)
    check(code == 2, f"exit code {code} for a missing model file, expected 2")
    check("grasp_arm" in text and "refused its configuration" in text,
          "the launcher does not say that grasp_arm refused its configuration")
    check("no_such_model" in text, "the error does not name the missing model file")


def scenario_kill(args, run_dir, victim, moment, trigger):
    """kill -9 `victim` when `trigger(launch, coordinator_log)` first holds; the launcher restarts it."""
    launch = Launch(launch_argv(args, run_dir, ["--restart-on-crash", "--max-restarts", "2", "--camera-snapshots", "0"]),
                    os.path.join(args.work_dir, "launch.out"))
    coordinator_log = os.path.join(run_dir, "logs", "coordinator.log")

    def log_text():
        try:
            with open(coordinator_log, encoding="utf-8", errors="replace") as f:
                return f.read()
        except OSError:
            return ""

    wait_for(moment, lambda: trigger(launch, log_text()), launch, args.wall_timeout_s)
    pid = launch.pid(victim)
    check(pid is not None, f"no pid of {victim} in the launcher's output")
    print(f"kill -9 {victim} pid {pid} ({moment})", flush=True)
    os.kill(pid, signal.SIGKILL)
    code = launch.wait(args.wall_timeout_s + 120)
    check_no_orphans(launch)
    report = read_report(run_dir)
    check_harvested(report, expect_restarts={victim: 1})
    check(code == 0, f"coharvest_launch exit code {code}, expected 0")
    picked = check_nothing_repicked(run_dir)
    # A kill between the apple landing and the place result leaves that pick unrecorded (the
    # node is verified empty, so it is not approached again): fewer records than apples is fine.
    check(len(picked) <= report.get("apples_picked", 0),
          f"the journal records {len(picked)} pick(s) but only {report.get('apples_picked')} apple(s) are in the bin")


def scenario_orchard_row(args, run_dir, seed):
    """A generated tree of ~40 apples: >= 90 % of the reachable ones in the bin, no arm
    collisions, no false picks, the coordinator finished within the sim-time bound."""
    launch = Launch(launch_argv(args, run_dir, ["--seed", str(seed), "--camera-snapshots", "4"]),
                    os.path.join(args.work_dir, "launch.out"))
    code = launch.wait(args.wall_timeout_s + 120)
    check_no_orphans(launch)
    report = read_report(run_dir)
    keys = ("exit_reason", "seed", "apples_total", "apples_reachable", "apples_picked", "apples_picked_reachable",
            "apples_dropped",
            "false_picks", "picks_via_search_path", "collisions", "mean_cycle_s", "sim_time_s", "wall_time_s",
            "real_time_factor", "crashes")
    print("report: " + json.dumps({k: report.get(k) for k in keys}), flush=True)
    check(report.get("seed") == seed, f"report seed {report.get('seed')}, launched with {seed}")
    check(report.get("exit_reason") == "finished",
          f"exit_reason is {report.get('exit_reason')!r}, not 'finished' (sim-time bound {args.timeout_s:.0f} s)")
    check(code == 0, f"coharvest_launch exit code {code}, expected 0")
    sim_time = report.get("sim_time_s") or 0.0
    check(sim_time <= args.timeout_s, f"sim time {sim_time:.1f} s over the bound {args.timeout_s:.0f} s")
    reachable = report.get("apples_reachable") or 0
    check(reachable > 0, f"apples_reachable {reachable}: the ground truth never arrived or the tree has none")
    # Reachable apples in the bin: the arm also picks some the simulator's check calls unreachable.
    picked = report.get("apples_picked_reachable") or 0
    check(picked >= ORCHARD_ROW_MIN_PICK_RATE * reachable,
          f"{picked} of {reachable} reachable apples in the bin, under {ORCHARD_ROW_MIN_PICK_RATE:.0%}")
    check(report.get("collisions") == 0, f"{report.get('collisions')} arm collision(s)")
    check(report.get("false_picks") == 0, f"{report.get('false_picks')} false pick(s)")
    check_nothing_repicked(run_dir)
    check(os.path.exists(os.path.join(run_dir, "report.html")), "report.html was not written")


def after_first_pick(launch, _log):
    return re.search(r"picked [1-9]\d*/", launch.text()) is not None


def mid_approach(_launch, log):
    return re.search(r"-> grasp #\d+ approach_and_grasp", log) is not None


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--launch", required=True, help="the coharvest_launch binary")
    parser.add_argument("--source-dir", required=True, help="the project's source tree")
    parser.add_argument("--work-dir", required=True, help="scratch directory; the run directory is WORK/run")
    parser.add_argument("--scene", help="default: SOURCE/sim/scenes/orchard_row.yaml for orchard_row_seedN, else paper_two_apples.yaml")
    parser.add_argument("--timeout-s", type=float, default=600.0, help="sim seconds for the launcher's --timeout-s")
    parser.add_argument("--wall-timeout-s", type=float, default=1500.0, help="the launcher's --wall-timeout-s")
    parser.add_argument("--rtf", type=float, default=1.0, help="the simulator's real-time factor")
    parser.add_argument("scenario", choices=SCENARIOS)
    args = parser.parse_args()
    orchard_row = re.fullmatch(r"orchard_row_seed(\d+)", args.scenario)
    if args.scene is None:
        scene = "orchard_row.yaml" if orchard_row else "paper_two_apples.yaml"
        args.scene = os.path.join(args.source_dir, "sim", "scenes", scene)
    shutil.rmtree(args.work_dir, ignore_errors=True)
    os.makedirs(args.work_dir)
    run_dir = os.path.join(args.work_dir, "run")
    try:
        if args.scenario == "paper_two_apples":
            scenario_paper_two_apples(args, run_dir)
        elif args.scenario == "bad_scene":
            scenario_bad_scene(args, run_dir)
        elif args.scenario == "camera_faults":
            scenario_camera_faults(args, run_dir)
        elif args.scenario == "missing_model":
            scenario_missing_model(args, run_dir)
        elif args.scenario == "kill_coordinator":
            scenario_kill(args, run_dir, "coordinator", "the first apple in the bin", after_first_pick)
        elif args.scenario == "kill_grasp_arm":
            scenario_kill(args, run_dir, "grasp_arm", "the Grasp arm's first approach_and_grasp", mid_approach)
        elif orchard_row:
            scenario_orchard_row(args, run_dir, int(orchard_row.group(1)))
    except Failure as failure:
        print(f"FAILED {args.scenario}: {failure} (run directory {run_dir}, logs in {run_dir}/logs)", flush=True)
        return 1
    print(f"PASSED {args.scenario}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
