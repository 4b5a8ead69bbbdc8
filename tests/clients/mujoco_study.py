#!/usr/bin/env python3
"""Learning on a MuJoCo plant that differs from the controller's model: a table per case.

Each case runs MuJoCo's own optimum (mujoco_optimum.py: toppra on mj_inverse, with the
plant's options), then the MuJoCo plant (mujoco_plant.py) and our controller against it, in
lockstep, on the `arm6` scenario (the UR5e with its 5 kg payload), and prints every trial's
time against MuJoCo's optimum, the end, and the exit code.

    python3 tests/clients/mujoco_study.py --bin target/release [--case NAME ...] [--json FILE]

What the controller's model is told (the `armature` and `friction` keys of the arm6 robot
table) and what the plant simulates are set per case; `--list` prints the cases.
"""

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
REPO = HERE.parent.parent
PAYLOAD = ["--payload", "5.0", "0", "0", "0.05"]
ARMATURE = "0.1"


def cases():
    """name -> (plant options, keys added to the model's robot table, learners)."""
    out = {
        "urdf": ([], "", ["seeded", "paper"]),
        "armature-stated": (["--armature", ARMATURE], "armature = [0.1, 0.1, 0.1, 0.1, 0.1, 0.1]",
                            ["seeded", "paper"]),
        "armature-not-stated": (["--armature", ARMATURE], "", ["seeded", "paper"]),
    }
    for seed in (1, 2, 3):
        out[f"scaled-{seed}"] = (["--armature", ARMATURE, "--scale-links", str(seed)],
                                 "armature = [0.1, 0.1, 0.1, 0.1, 0.1, 0.1]",
                                 ["seeded", "paper"])
        out[f"scaled-{seed}-friction"] = (
            ["--armature", ARMATURE, "--scale-links", str(seed), "--frictionloss", "1.0",
             "--damping", "0.5"],
            "armature = [0.1, 0.1, 0.1, 0.1, 0.1, 0.1]", ["seeded", "paper"])
    return out


def config_with(keys: str, folder: Path) -> Path:
    """launch.toml with `keys` added to the arm6 robot table."""
    text = (REPO / "launch.toml").read_text()
    start = text.index("[scenarios.arm6]")
    line = text.index("robot = ", start)
    end = text.index("\n", line)
    robot = text[line:end]
    if keys:
        robot = re.sub(r"\}\s*$", f", {keys} }}", robot)
    path = folder / "launch.toml"
    path.write_text(text[:line] + robot + text[end:])
    return path


def run(cmd, timeout, **kw):
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, **kw)


def one(name, plant_opts, keys, learner, bindir: Path, work: Path):
    cfg = config_with(keys, work)
    opt_json = work / "optimum.json"
    r = run([sys.executable, str(HERE / "mujoco_optimum.py"), "--scenario", "arm6",
             "--launch", str(bindir / "launch"), "--json", str(opt_json), *PAYLOAD,
             *plant_opts], 600, cwd=work)
    if r.returncode != 0:
        raise SystemExit(f"{name}: mujoco_optimum.py failed:\n{r.stderr}")
    optimum = json.loads(opt_json.read_text())["optimal_time_s"]
    instance = f"study-{os.getpid()}-{name}-{learner}"
    plant = subprocess.Popen([sys.executable, str(HERE / "mujoco_plant.py"), "--instance",
                              instance, "--mode", "lockstep", *PAYLOAD, *plant_opts],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=work)
    report = work / f"report-{learner}.json"
    t0 = time.monotonic()
    c = run([str(bindir / "controller"), "--config", str(cfg), "--scenario", "arm6", "--mode",
             "lockstep", "--instance", instance, "--learner", learner, "--rerun", "off",
             "--shutdown-plant", "--state", str(work / f"state-{learner}.json"), "--report",
             str(report)], 900, cwd=work)
    wall = time.monotonic() - t0
    try:
        plant.wait(timeout=30)
    except subprocess.TimeoutExpired:
        plant.kill()
    rep = json.loads(report.read_text()) if report.exists() else {}
    trials = []
    for t in rep.get("trials", []):
        o = t
        trials.append({
            "trial": o["trial"], "time_s": o["time_s"], "delta": o["delta"],
            "gap_percent": 100.0 * (o["time_s"] / optimum - 1.0),
            "deviation": o.get("max_path_deviation"), "failure": o.get("failure"),
            "contacts": len(o.get("contacts", [])),
        })
    learned = rep.get("learned_time_s")
    return {
        "case": name, "learner": learner, "plant": plant_opts, "model_keys": keys,
        "mujoco_optimal_time_s": optimum, "model_optimal_time_s": rep.get("optimal_time_s"),
        "exit": c.returncode, "converged": rep.get("converged"),
        "learned_time_s": learned, "learned_trial": rep.get("learned_trial"),
        "gap_percent": None if learned is None else 100.0 * (learned / optimum - 1.0),
        "trials": trials, "wall_s": wall,
        "controller_tail": c.stdout.strip().splitlines()[-3:] + c.stderr.strip().splitlines()[-3:],
    }


def show(res):
    print(f"\n## {res['case']} / {res['learner']}: plant {' '.join(res['plant']) or '(URDF as is)'};"
          f" model told: {res['model_keys'] or 'nothing'}")
    print(f"MuJoCo optimum {res['mujoco_optimal_time_s']:.6f} s, model optimum "
          f"{res['model_optimal_time_s']}, exit {res['exit']}, converged {res['converged']}, "
          f"learned {res['learned_time_s']} (trial {res['learned_trial']}), "
          f"gap {res['gap_percent'] if res['gap_percent'] is None else round(res['gap_percent'], 4)} %,"
          f" wall {res['wall_s']:.1f} s")
    print("| trial | time s | vs MuJoCo % | delta | deviation | end |")
    print("|---|---|---|---|---|---|")
    for t in res["trials"]:
        dev = "-" if t["deviation"] is None else f"{t['deviation']:.4f}"
        print(f"| {t['trial']} | {t['time_s']:.6f} | {t['gap_percent']:+.3f} | {t['delta']:+.4f} |"
              f" {dev} | {t['failure'] or ('contact' if t['contacts'] else 'ok')} |")
    if res["exit"] != 0:
        print("controller's last lines:", *res["controller_tail"], sep="\n  ")


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--bin", type=Path, required=True, help="folder with launch and controller")
    p.add_argument("--case", action="append", help="a case (repeatable; default: all)")
    p.add_argument("--learner", action="append", help="seeded and/or paper (default: both)")
    p.add_argument("--list", action="store_true")
    p.add_argument("--json", type=Path)
    a = p.parse_args()
    all_cases = cases()
    if a.list:
        for k, (po, mk, _) in all_cases.items():
            print(f"{k}: plant {' '.join(po) or '-'}; model {mk or '-'}")
        return
    results = []
    for name in a.case or list(all_cases):
        if name not in all_cases:
            raise SystemExit(f"unknown case {name!r}; --list shows them")
        po, mk, learners = all_cases[name]
        for learner in a.learner or learners:
            with tempfile.TemporaryDirectory(prefix=f"study-{name}-") as d:
                res = one(name, po, mk, learner, a.bin.resolve(), Path(d))
            show(res)
            results.append(res)
            sys.stdout.flush()
    if a.json:
        a.json.write_text(json.dumps({"runs": results}, indent=1))


if __name__ == "__main__":
    main()
