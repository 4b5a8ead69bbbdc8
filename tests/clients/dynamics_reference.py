#!/usr/bin/env python3
"""An independent check of the planner's dynamics with joint drives (armature, friction).

Reads plans written by `launch plan --json --detail` (the grid, the joint path q, q', q'' at
its points, the coefficients of equation (7) there, the optimum, the limits and the drives)
and recomputes them with other implementations:

- pinocchio (`pip install pin`): the URDF read by pinocchio's own parser, the payload added to
  the last joint's body at the tool frame, `model.armature` set; the coefficients
  `c = M(q) q'` (CRBA), `d = rnea(q, q', q'') - g(q)`, `e = g(q) + fc sign(q')`, `v = fv q'`
  (and `band = fc` where `q' = 0`) against ours;
- toppra 0.6.10 (without viscous friction): TOPP-RA with pinocchio's RNEA as its inverse
  dynamics (`JointTorqueConstraint`, the Coulomb friction as its `fs_coef`, the interpolation
  discretization) and the URDF's velocity limits, on *our* grid and with *our* q, q', q'' at
  its points (a path object that returns them), timed by the same formula
  `sum 2 Delta / (sdot_i + sdot_i+1)`: the optimal time and profile against ours;
- MuJoCo, where it is installed (`pip install mujoco`; optional): the URDF compiled by
  MuJoCo, the payload a point mass on the tip's body, `dof_armature` and `dof_damping` set;
  the coefficients from `mj_inverse` (`c = ID(q, 0, q') - g`, `d + v` and `4 d + 2 v` from
  `ID(q, q', q'')` and `ID(q, 2 q', 4 q'')`, `e = g + fc sign(q')`) against ours;
- with viscous friction (which toppra's rows cannot say): our optimum checked against the
  exact torque `rnea(q, q' sdot, q' sddot + q'' sdot^2) + fc sign(q') + fv q' sdot` at every
  grid point with the sddot of both intervals next to it (what the interpolation
  discretization imposes), within the URDF's effort limits.

Prints one `case NAME: ...` line per plan and a `RESULT {json}` line with the figures; exits 1
when a figure is out of its tolerance, 2 when a package is missing.
"""

import argparse
import json
import logging
import sys

try:
    import numpy as np
    import pinocchio as pin
    import toppra
    import toppra.algorithm as talgo
    import toppra.constraint as tcons
except ImportError as e:  # a missing package is its own exit code: the caller says which
    print(f"missing package: {e}", file=sys.stderr)
    sys.exit(2)
try:
    import mujoco
except ImportError:
    mujoco = None


class GridPath(toppra.interpolator.AbstractGeometricPath):
    """A geometric path known only at the grid points: q, q', q'' as given."""

    def __init__(self, s, q, dq, ddq):
        self.s = np.asarray(s, dtype=float)
        self.values = [np.asarray(v, dtype=float) for v in (q, dq, ddq)]

    def __call__(self, path_positions, order=0):
        ss = np.atleast_1d(np.asarray(path_positions, dtype=float))
        idx = np.searchsorted(self.s, ss)
        idx = np.clip(idx, 0, len(self.s) - 1)
        if not np.array_equal(self.s[idx], ss):
            raise ValueError("the path is known at the grid points only")
        out = self.values[order][idx]
        return out if np.ndim(path_positions) else out[0]

    @property
    def dof(self):
        return self.values[0].shape[1]

    @property
    def path_interval(self):
        return np.array([self.s[0], self.s[-1]])

    @property
    def waypoints(self):
        return self.s, self.values[0]


def pinocchio_model(urdf, tip, mass, com):
    """The URDF arm with a point payload `mass` at `com` (tip frame) on the tip's joint."""
    model = pin.buildModelFromUrdf(urdf)
    frame = model.frames[model.getFrameId(tip)]
    lever = frame.placement.act(np.asarray(com, dtype=float))
    model.inertias[frame.parentJoint] = model.inertias[frame.parentJoint] + pin.Inertia(
        mass, lever, np.zeros((3, 3))
    )
    return model


def coefficients(model, data, plan, fc, fv):
    """Pinocchio's c, d, e, v, band at the plan's grid points."""
    det = plan["detail"]
    n = model.nv
    out = {k: [] for k in ("c", "d", "e", "v", "band")}
    zero = np.zeros(n)
    for q, dq, ddq in zip(det["q"], det["dq"], det["ddq"]):
        q, dq, ddq = (np.asarray(v, dtype=float) for v in (q, dq, ddq))
        g = pin.rnea(model, data, q, zero, zero).copy()
        mass = pin.crba(model, data, q)
        mass = np.triu(mass) + np.triu(mass, 1).T
        out["c"].append(mass @ dq)
        out["d"].append(pin.rnea(model, data, q, dq, ddq) - g)
        out["e"].append(g + fc * np.sign(dq))
        out["v"].append(fv * dq)
        out["band"].append(np.where(dq == 0.0, fc, 0.0))
    return {k: np.array(v) for k, v in out.items()}


def mujoco_coefficients(urdf, tip, mass, com, plan, fc, fv):
    """MuJoCo's c, d, e, v at the plan's grid points (mj_inverse, armature and damping)."""
    det = plan["detail"]
    spec = mujoco.MjSpec.from_file(urdf)
    body = next(b for b in spec.bodies if b.name == tip)
    body.add_body(
        name="payload",
        pos=list(map(float, com)),
        mass=float(mass),
        ipos=[0.0, 0.0, 0.0],
        iquat=[1.0, 0.0, 0.0, 0.0],
        inertia=[1e-20] * 3,
        explicitinertial=True,
    )
    model = spec.compile()
    model.dof_armature[:] = det["armature"]
    model.dof_damping[:] = fv
    data = mujoco.MjData(model)

    def inverse(q, qd, qdd):
        data.qpos[:], data.qvel[:], data.qacc[:] = q, qd, qdd
        mujoco.mj_inverse(model, data)
        return data.qfrc_inverse.copy()

    out = {k: [] for k in ("c", "d", "e", "v")}
    for q, dq, ddq in zip(det["q"], det["dq"], det["ddq"]):
        q, dq, ddq = (np.asarray(v, dtype=float) for v in (q, dq, ddq))
        zero = np.zeros_like(q)
        g = inverse(q, zero, zero)
        once = inverse(q, dq, ddq) - g  # d + v
        twice = inverse(q, 2.0 * dq, 4.0 * ddq) - g  # 4 d + 2 v
        v = (4.0 * once - twice) / 2.0
        out["c"].append(inverse(q, zero, dq) - g)
        out["d"].append(once - v)
        out["e"].append(g + fc * np.sign(dq))
        out["v"].append(v)
    return {k: np.array(v) for k, v in out.items()}


def worst_relative(ours, ref, floor=0.0):
    """max |ours - ref| / scale over every entry, the scale of a joint the largest |ref| of
    that joint along the path, at least a millionth of the largest of every joint and at least
    `floor` (a column that is zero up to rounding, the gravity torque of a vertical axis or a
    viscous term without friction, has no scale of its own)."""
    ours, ref = np.asarray(ours, dtype=float), np.asarray(ref, dtype=float)
    scale = np.max(np.abs(ref), axis=0)
    scale = np.maximum(scale, max(1e-6 * np.max(scale), floor))
    scale = np.where(scale > 0.0, scale, 1.0)
    return float(np.max(np.abs(ours - ref) / scale))


def path_time(s, sd):
    s, sd = np.asarray(s), np.asarray(sd)
    return float(np.sum(2.0 * np.diff(s) / (sd[:-1] + sd[1:])))


class Warnings(logging.Handler):
    """Collects toppra's warnings (a numerical retry changes its profile by 0.1 %)."""

    def __init__(self):
        super().__init__(logging.WARNING)
        self.messages = []

    def emit(self, record):
        self.messages.append(record.getMessage())


def toppra_optimum(model, data, plan, fc):
    """toppra's optimal time and sdot^2 on our grid with our joint path."""
    det = plan["detail"]
    s = np.array([p[0] for p in plan["profile"]])
    path = GridPath(s, det["q"], det["dq"], det["ddq"])

    def inv_dyn(q, qd, qdd):
        return pin.rnea(model, data, q, qd, qdd).copy()

    tau_lim = np.vstack((-model.effortLimit, model.effortLimit)).T
    constraints = [
        tcons.JointTorqueConstraint(
            inv_dyn,
            tau_lim,
            fc,
            discretization_scheme=tcons.DiscretizationType.Interpolation,
        ),
        tcons.JointVelocityConstraint(model.velocityLimit),
    ]
    acc = det["acceleration_limits"]
    if any(a is not None for a in acc):
        alim = np.array([a if a is not None else 1e12 for a in acc])
        constraints.append(
            tcons.JointAccelerationConstraint(
                alim, discretization_scheme=tcons.DiscretizationType.Interpolation
            )
        )
    handler = Warnings()
    logging.getLogger("toppra").addHandler(handler)
    try:
        instance = talgo.TOPPRA(constraints, path, gridpoints=s, solver_wrapper="seidel")
        _, sd, _ = instance.compute_parameterization(0.0, 0.0)
    finally:
        logging.getLogger("toppra").removeHandler(handler)
    if sd is None or np.isnan(sd).any():
        raise RuntimeError("toppra found no parameterization")
    return path_time(s, sd), np.asarray(sd) ** 2, handler.messages


def exact_feasibility(model, data, plan, fc, fv):
    """The largest violation of the effort limits by the exact torques along our optimum,
    relative to the limit, and the largest use of a limit (1: at it)."""
    det = plan["detail"]
    sd = np.array([p[1] for p in plan["profile"]])
    sdd = np.asarray(plan["sddot"], dtype=float)
    lim = np.asarray(model.effortLimit, dtype=float)
    worst_violation, worst_use = 0.0, 0.0
    for k, (q, dq, ddq) in enumerate(zip(det["q"], det["dq"], det["ddq"])):
        q, dq, ddq = (np.asarray(v, dtype=float) for v in (q, dq, ddq))
        x = sd[k] ** 2
        for j in (k - 1, k):
            if not 0 <= j < len(sdd):
                continue
            qd = dq * sd[k]
            qdd = dq * sdd[j] + ddq * x
            # Friction against the motion along the path (at rest: the motion starting
            # along it); a joint resting along the path: either way.
            tau = pin.rnea(model, data, q, qd, qdd) + fc * np.sign(dq) + fv * qd
            band = np.where(dq == 0.0, fc, 0.0)
            over = np.maximum(tau + band - lim, -lim - (tau - band))
            worst_violation = max(worst_violation, float(np.max(np.maximum(over, 0.0) / lim)))
            worst_use = max(worst_use, float(np.max((np.abs(tau) + band) / lim)))
    return worst_violation, worst_use


def check(args, name, plan):
    det = plan.get("detail")
    if det is None:
        raise RuntimeError(f"{name}: the plan has no detail (launch plan --json --detail)")
    model = pinocchio_model(args.urdf, args.tip, args.payload_mass, args.payload_com)
    model.armature = np.asarray(det["armature"], dtype=float)
    data = model.createData()
    fc = np.asarray(det["coulomb"], dtype=float)
    fv = np.asarray(det["viscous"], dtype=float)
    ref = coefficients(model, data, plan, fc, fv)
    result = {"case": name, "optimal_time_s": plan["optimal_time_s"]}
    result["solves"] = len(det["solve_times"])
    # A torque scale for the columns that are zero but for rounding (a vertical axis's gravity
    # torque, a viscous term without friction, MuJoCo's d and v separated from two calls): a
    # thousandth of the largest gravity torque.
    floor = 1e-3 * float(np.max(np.abs(ref["e"])))
    result["coefficients_rel"] = max(worst_relative(det[k], ref[k], floor) for k in ref)
    result["per_coefficient_rel"] = {k: worst_relative(det[k], ref[k], floor) for k in ref}
    result["limits_agree"] = bool(
        np.array_equal(np.asarray(det["tau_max"]), model.effortLimit)
        and np.array_equal(np.asarray(det["velocity_limits"], dtype=float), model.velocityLimit)
    )
    result["joints_at_rest_on_grid"] = int(np.sum(np.asarray(det["dq"]) == 0.0))
    failures = []
    if mujoco is not None:
        mj = mujoco_coefficients(
            args.urdf, args.tip, args.payload_mass, args.payload_com, plan, fc, fv
        )
        result["mujoco_coefficients_rel"] = max(
            worst_relative(det[k], mj[k], floor) for k in mj
        )
        if result["mujoco_coefficients_rel"] > args.coeff_tol:
            failures.append(
                f"MuJoCo's coefficients differ by {result['mujoco_coefficients_rel']:.2e}"
            )
    if result["coefficients_rel"] > args.coeff_tol:
        failures.append(f"coefficients differ by {result['coefficients_rel']:.2e} relative")
    if not result["limits_agree"]:
        failures.append("the limits pinocchio read differ from ours")
    ours_x = np.array([p[1] for p in plan["profile"]]) ** 2
    if np.any(fv != 0.0):
        viol, use = exact_feasibility(model, data, plan, fc, fv)
        result["exact_violation_rel"] = viol
        result["exact_peak_use"] = use
        if viol > args.feasible_tol:
            failures.append(f"the exact torque exceeds a limit by {viol:.2e} of it")
    else:
        t, x, warnings = toppra_optimum(model, data, plan, fc)
        result["toppra_time_s"] = t
        result["time_rel"] = abs(t - plan["optimal_time_s"]) / plan["optimal_time_s"]
        result["profile_rel"] = float(np.max(np.abs(x - ours_x)) / np.max(ours_x))
        result["toppra_warnings"] = warnings
        if result["time_rel"] > args.time_tol:
            failures.append(f"toppra's time differs by {result['time_rel']:.2e} relative")
        if warnings:
            failures.append(f"toppra warned: {warnings[0]}")
    result["failures"] = failures
    return result


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--urdf", required=True)
    p.add_argument("--tip", required=True)
    p.add_argument("--payload-mass", type=float, default=0.0)
    p.add_argument("--payload-com", type=float, nargs=3, default=[0.0, 0.0, 0.0])
    p.add_argument("--coeff-tol", type=float, default=1e-9)
    p.add_argument("--time-tol", type=float, default=1e-6)
    p.add_argument("--feasible-tol", type=float, default=1e-9)
    p.add_argument("plans", nargs="+", help="NAME=FILE: a plan of `launch plan --json --detail`")
    args = p.parse_args()
    ok = True
    for spec in args.plans:
        name, _, file = spec.partition("=")
        with open(file) as f:
            plan = json.load(f)
        r = check(args, name, plan)
        figures = ", ".join(
            f"{k} {r[k]:.3e}" if isinstance(r[k], float) else f"{k} {r[k]}"
            for k in (
                "optimal_time_s",
                "toppra_time_s",
                "time_rel",
                "profile_rel",
                "coefficients_rel",
                "mujoco_coefficients_rel",
                "exact_violation_rel",
                "exact_peak_use",
                "solves",
            )
            if k in r
        )
        print(f"case {name}: {figures}" + (f"; FAILED: {'; '.join(r['failures'])}" if r["failures"] else ""))
        print("RESULT " + json.dumps(r))
        ok &= not r["failures"]
    sys.exit(0 if ok else 1)


if __name__ == "__main__":
    main()
