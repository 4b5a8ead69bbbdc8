#!/usr/bin/env python3
"""MuJoCo's own time-optimal motion along a scenario's path, computed independently of our
solver: TOPP-RA (toppra 0.6.10) on MuJoCo's inverse dynamics (`mj_inverse`) of the robot
that tests/clients/mujoco_plant.py simulates, with the same model options.

    pip install mujoco toppra==0.6.10
    python3 tests/clients/mujoco_optimum.py --scenario arm6 --payload 5.0 0 0 0.05 \\
        --armature 0.1 --json optimum.json

The path: its joint positions q(s) and their derivatives q'(s), q''(s) at the N + 1 points of
a uniform grid on [0, 1], from our side (`launch plan --scenario S --grid N --json --joints`,
run here with `--launch`, or read from `--plan-json`), so that both solvers follow the same
path bit for bit (for a joint-space spline q(s) is the path itself; for a task-space path, our
inverse kinematics). TOPP-RA runs on exactly these grid points.

Constraints: the joint torque limits (the model's, or `--tau-max`, as the plant saturates)
on tau = M(q) q'' sdot^2 ... computed by mj_inverse (armature and joint damping included);
`--frictionloss` enters as dry friction, sign(q'(s)) f, TOPP-RA's own term (MuJoCo's
frictionloss is a constraint that mj_inverse cannot give for a motion yet to be found, so it
is left out of mj_inverse); the joint velocity limits the scenario uses (`--vlim`, default:
the URDF's `velocity`). Damping is velocity-linear, which TOPP-RA's form
a(s) sddot + b(s) sdot^2 + c(s) cannot express: it enters b at sdot = 1, an approximation
that is said on stderr when damping is set. Rest to rest. The optimal time is the sum over
the grid intervals of 2 ds / (sdot_i + sdot_i+1) (constant sddot per interval).

Prints the optimal time; `--json PATH` writes it with the grid, sdot and the options.
"""

import argparse
import json
import os
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import mujoco
import numpy as np
import toppra
import toppra.algorithm as ta
import toppra.constraint as tc

sys.path.insert(0, str(Path(__file__).resolve().parent))
import mujoco_plant  # noqa: E402  (the plant's model builder: the same options, the same robot)


class GridPath(toppra.interpolator.AbstractGeometricPath):
    """q(s), q'(s), q''(s) given at the grid points (TOPP-RA evaluates the path only there)."""

    def __init__(self, s, q, dq, ddq):
        self.s, self.values = np.asarray(s), [np.asarray(v) for v in (q, dq, ddq)]

    def __call__(self, ss, order=0):
        ss = np.atleast_1d(ss)
        idx = np.searchsorted(self.s, ss)
        idx = np.clip(idx, 0, len(self.s) - 1)
        if not np.allclose(self.s[idx], ss, rtol=0, atol=1e-12):
            raise ValueError("the path is known at the grid points only")
        return self.values[order][idx]

    @property
    def dof(self):
        return self.values[0].shape[1]

    @property
    def path_interval(self):
        return np.array([self.s[0], self.s[-1]])


def urdf_velocity_limits(path):
    """The `<limit velocity>` of each non-fixed joint of a URDF, in file order."""
    root = ET.parse(path).getroot()
    return [float(j.find("limit").get("velocity", "inf")) for j in root.iter("joint")
            if j.get("type") in ("revolute", "prismatic", "continuous")
            and j.find("limit") is not None]


def plan_joints(args):
    """Our grid and joint path: from `--plan-json`, or by running `launch plan`."""
    if args.plan_json:
        plan = json.loads(Path(args.plan_json).read_text())
    else:
        cmd = [args.launch, "plan", "--scenario", args.scenario, "--grid", str(args.grid),
               "--json", "--joints"]
        if args.config:
            cmd += ["--config", args.config]
        done = subprocess.run(cmd, capture_output=True, text=True)
        if done.returncode != 0:
            raise SystemExit(f"mujoco_optimum: {' '.join(cmd)} failed: {done.stderr.strip()}")
        plan = json.loads(done.stdout)
    if "joints" not in plan:
        raise SystemExit("mujoco_optimum: the plan has no `joints` (run launch plan --joints)")
    return plan


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenario", default="arm6")
    p.add_argument("--config", help="launch.toml for `launch plan` (default: its own)")
    target = os.environ.get("CARGO_TARGET_DIR") or Path(__file__).resolve().parents[2] / "target"
    p.add_argument("--launch", default=str(Path(target) / "release/launch"),
                   help="the launch binary that prints the plan (default: the release build)")
    p.add_argument("--plan-json", help="read `launch plan --json --joints` output from here")
    p.add_argument("--grid", type=int, default=1000, help="grid intervals N")
    p.add_argument("--vlim", help="joint velocity limits, rad/s (default: the URDF's)")
    p.add_argument("--json", help="write the result to this file")
    mujoco_plant.add_model_options(p)
    args = p.parse_args()
    # The plant's builder: the same model, options and torque limits. Its timestep and
    # integrator do not enter the inverse dynamics.
    args.rate, args.substeps, args.integrator = 1000.0, 1, "rk4"
    model, tau_max = mujoco_plant.build_model(args, inverse=True)
    data = mujoco.MjData(model)
    n = model.nv
    friction = np.array(mujoco_plant.per_joint(args.frictionloss, n, "--frictionloss")
                        if args.frictionloss else [0.0] * n)
    if args.damping:
        print("mujoco_optimum: joint damping is linear in sdot; TOPP-RA takes it at sdot = 1 "
              "(approximate)", file=sys.stderr)
    if args.vlim:
        vlim = np.array(mujoco_plant.per_joint(args.vlim, n, "--vlim"))
    elif str(args.model).endswith(".urdf"):
        vlim = np.array(urdf_velocity_limits(args.model))
    else:
        vlim = np.full(n, np.inf)

    plan = plan_joints(args)
    j = plan["joints"]
    path = GridPath(j["s"], j["q"], j["dq"], j["ddq"])
    if path.dof != n:
        raise SystemExit(f"mujoco_optimum: the path has {path.dof} joints, the model {n}")

    def inverse_dynamics(q, qd, qdd):
        data.qpos[:], data.qvel[:], data.qacc[:] = q, qd, qdd
        mujoco.mj_inverse(model, data)
        return data.qfrc_inverse.copy()

    constraints = [
        tc.JointTorqueConstraint(inverse_dynamics, np.stack([-tau_max, tau_max], axis=1),
                                 friction),
        tc.JointVelocityConstraint(np.stack([-vlim, vlim], axis=1)),
    ]
    grid = np.asarray(j["s"])
    solver = ta.TOPPRA(constraints, path, gridpoints=grid, parametrizer="ParametrizeConstAccel")
    _, sdot, _ = solver.compute_parameterization(0.0, 0.0)
    if sdot is None:
        raise SystemExit("mujoco_optimum: TOPP-RA found no feasible motion along the path")
    time_s = float(np.sum(2.0 * np.diff(grid) / (sdot[:-1] + sdot[1:])))
    print(f"mujoco optimum {time_s:.6f} s (ours {plan['optimal_time_s']:.6f} s), "
          f"grid {len(grid) - 1}")
    if args.json:
        Path(args.json).write_text(json.dumps({
            "scenario": args.scenario, "optimal_time_s": time_s,
            "ours_optimal_time_s": plan["optimal_time_s"], "grid": len(grid) - 1,
            "tau_max": tau_max.tolist(), "vlim": vlim.tolist(),
            "options": {k: getattr(args, k) for k in ("armature", "damping", "frictionloss",
                                                        "scale_links", "payload")},
            "s": grid.tolist(), "sdot": sdot.tolist()}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
