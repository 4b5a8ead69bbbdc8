#!/usr/bin/env python3
"""A plant for the tol controller, simulated by MuJoCo: an example of PROTOCOL.md.

Start it, then the controller on the same instance:

    pip install mujoco iceoryx2==0.10.0
    python3 tests/clients/mujoco_plant.py --instance lab --mode lockstep \\
        --payload 5.0 0 0 0.05
    target/release/controller --instance lab --mode lockstep --scenario arm6 \\
        --rerun off --shutdown-plant

The robot: a URDF or MJCF file (default: the UR5e of assets/urdf), driven by torque: one
motor per joint, no gear, no control range; each command is saturated here at the robot's
torque limits (the URDF's `effort`, MuJoCo's `actuatorfrcrange`, or `--tau-max`), which
`tau_applied` and FLAG_SATURATED report. `--payload MASS X Y Z` welds a point mass to
`--payload-body` (the arm6 scenario's 5 kg at 0.05 m along the tool's z). `--armature`,
`--damping` and `--frictionloss` set MuJoCo's joint properties (one value, or one per joint);
`--scale-links SEED` scales each link's mass and rotational inertia by factors drawn from
SEED in [0.8, 1.2] (two per link; the payload is not scaled).

Integration: MuJoCo's RK4, timestep 1 / (rate * substeps) (1 ms at 1 kHz), the torque held
over the tick. RK4 because our own plant integrates with RK4 (two substeps per tick): the
semi-implicit Euler MuJoCo defaults to is first order and drifts from it by far more than
the learners resolve. Choose another with `--integrator`.

What it does (PROTOCOL.md): serves the trial requests (reset, start, stop after braking to
rest, shutdown); ticks in lockstep (one tick per answering command, the watchdog after
`--peer-timeout` s without one) or realtime (absolute deadlines, the fresh command applied
as it arrives, a late one within `--max-late-ticks`, the last torque held for `--hold-ticks`,
then the brake, the watchdog after `--watchdog-ticks`); publishes `tol/state` and
`tol/observe/state` and no diagnostics (the controller measures the path deviation itself).
It does not check the reset's fingerprint (a hash of our launch.toml) and answers without one.
"""

import argparse
import ctypes as C
import os
import signal
import sys
import time
from pathlib import Path

import iceoryx2 as iox2
import mujoco
import numpy as np

# ---- Payloads (PROTOCOL.md, "Payloads") -------------------------------------------------

MAX_JOINTS = 12
F64x12 = C.c_double * MAX_JOINTS


class Payload(C.Structure):
    """A payload registered under its `TYPE_NAME`, as iceoryx2 requires."""

    @classmethod
    def type_name(cls):
        return cls.TYPE_NAME


class TorqueCommand(Payload):
    TYPE_NAME = "tol::TorqueCommand.v1"
    _fields_ = [("seq", C.c_uint64), ("trial", C.c_uint32), ("actuator_count", C.c_uint32),
                ("state_seq", C.c_uint64), ("plant_time", C.c_double), ("tau", F64x12)]


class StateSample(Payload):
    TYPE_NAME = "tol::StateSample.v1"
    _fields_ = [("seq", C.c_uint64), ("trial", C.c_uint32), ("joint_count", C.c_uint32),
                ("actuator_count", C.c_uint32), ("flags", C.c_uint32),
                ("plant_time", C.c_double), ("q", F64x12), ("qd", F64x12),
                ("tau_applied", F64x12), ("late_commands", C.c_uint64),
                ("refused_commands", C.c_uint64)]


class TrialRequest(Payload):
    TYPE_NAME = "tol::TrialRequest.v2"
    _fields_ = [("id", C.c_uint64), ("kind", C.c_uint32), ("trial", C.c_uint32),
                ("q0", F64x12), ("qd0", F64x12), ("joint_count", C.c_uint32),
                ("fingerprint_count", C.c_uint32), ("fingerprint", C.c_uint64 * 4)]


class TrialResponse(Payload):
    TYPE_NAME = "tol::TrialResponse.v2"
    _fields_ = [("id", C.c_uint64), ("kind", C.c_uint32), ("accepted", C.c_uint32),
                ("trial", C.c_uint32), ("error_code", C.c_uint32), ("plant_time", C.c_double),
                ("fingerprint_count", C.c_uint32), ("reserved", C.c_uint32),
                ("fingerprint", C.c_uint64 * 4)]


for _t, _size in [(TorqueCommand, 128), (StateSample, 336), (TrialRequest, 248),
                  (TrialResponse, 72)]:
    assert C.sizeof(_t) == _size and C.alignment(_t) == 8, _t.TYPE_NAME

REQ_RESET, REQ_START, REQ_STOP, REQ_SHUTDOWN = 1, 2, 3, 4
FLAG_SATURATED, FLAG_WATCHDOG, FLAG_FAULT = 1 << 0, 1 << 1, 1 << 2
FLAG_REFUSED, FLAG_LATE, FLAG_STOPPING = 1 << 3, 1 << 4, 1 << 5
ERR_NONE, ERR_COUNT_OUT_OF_RANGE, ERR_NON_FINITE, ERR_LENGTH_MISMATCH = 0, 1, 2, 3
ERR_UNKNOWN_KIND, ERR_REFUSED, ERR_STOP_FAILED = 4, 5, 9
EVENT_STATE, EVENT_TRIAL_RESPONSE = iox2.EventId.new(1), iox2.EventId.new(2)

REST_SPEED = 1e-4  # rad/s: at rest below this on every joint
HOLD_SPEED = 1e-2  # rad/s: the brake holds position below this
HOLD_HZ = 10.0  # bandwidth of the position hold
MAX_BRAKE_TICKS = 10_000

# ---- The robot in MuJoCo ----------------------------------------------------------------


def per_joint(text, n, what):
    """One value for every joint, or a comma-separated value per joint."""
    values = [float(v) for v in text.split(",")]
    if len(values) == 1:
        values *= n
    if len(values) != n:
        raise SystemExit(f"mujoco_plant: {what} has {len(values)} values, the robot {n} joints")
    return values


def build_model(args, inverse=False):
    """The MuJoCo model of `args.model` with the options applied, and its torque limits.
    `inverse`: for mj_inverse, without the frictionloss (a constraint force that inverse
    dynamics cannot know; mujoco_optimum.py adds it as dry friction)."""
    spec = mujoco.MjSpec.from_file(str(args.model))
    joints = list(spec.joints)
    n = len(joints)
    if n == 0 or n > MAX_JOINTS:
        raise SystemExit(f"mujoco_plant: {args.model} has {n} joints (1..={MAX_JOINTS})")
    for name, value in [("armature", args.armature), ("damping", args.damping),
                        ("frictionloss", args.frictionloss)]:
        if value is not None and not (inverse and name == "frictionloss"):
            for joint, v in zip(joints, per_joint(value, n, "--" + name)):
                setattr(joint, name, [v, 0.0, 0.0] if name == "damping" else v)
    if args.scale_links is not None:
        rng = np.random.default_rng(args.scale_links)
        for joint in joints:
            body = joint.parent
            mass_f, inertia_f = rng.uniform(0.8, 1.2, size=2)
            body.mass *= mass_f
            body.inertia = body.inertia * inertia_f
            body.fullinertia = body.fullinertia * inertia_f
    if args.payload is not None:
        mass, x, y, z = args.payload
        holder = spec.body(args.payload_body)
        if holder is None:
            raise SystemExit(f"mujoco_plant: no body `{args.payload_body}` for the payload")
        # A body in the holder's frame whose centre of mass is the point (x, y, z).
        load = holder.add_body(name="payload")
        load.mass, load.ipos, load.inertia = mass, [x, y, z], [0.0, 0.0, 0.0]
        load.explicitinertial = True
    for joint in joints:
        spec.add_actuator(name=joint.name, target=joint.name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
    spec.option.timestep = 1.0 / (args.rate * args.substeps)
    spec.option.integrator = getattr(mujoco.mjtIntegrator, "mjINT_" + args.integrator.upper())
    model = spec.compile()
    if model.nq != n or model.nv != n:
        raise SystemExit("mujoco_plant: only hinge and slide joints (one coordinate each)")
    if args.tau_max is not None:
        tau_max = np.array(per_joint(args.tau_max, n, "--tau-max"))
    else:
        limited = model.jnt_actfrclimited.astype(bool)
        tau_max = np.where(limited, model.jnt_actfrcrange[:, 1], np.inf)
    return model, tau_max


class Robot:
    """The simulated robot: state, one tick under a held torque, the brake."""

    def __init__(self, args):
        self.model, self.tau_max = build_model(args)
        self.data = mujoco.MjData(self.model)
        self.n = self.model.nv
        self.dt = 1.0 / args.rate
        self.substeps = args.substeps
        self.hold_at = None

    def q(self):
        return self.data.qpos.copy()

    def qd(self):
        return self.data.qvel.copy()

    def reset(self, q0):
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[:] = q0
        mujoco.mj_forward(self.model, self.data)
        self.hold_at = None

    def at_rest(self):
        return bool(np.all(np.abs(self.data.qvel) < REST_SPEED))

    def step(self, tau):
        """Holds `tau` (saturated here) over one tick; (applied, saturated, ok)."""
        applied = np.clip(tau, -self.tau_max, self.tau_max)
        self.data.ctrl[:] = applied
        for _ in range(self.substeps):
            mujoco.mj_step(self.model, self.data)
        ok = np.all(np.isfinite(self.data.qpos)) and np.all(np.isfinite(self.data.qvel))
        return applied, bool(np.any(applied != tau)), bool(ok)

    def inverse(self, qacc):
        """The joint torques that give `qacc` in the current state (MuJoCo's mj_inverse)."""
        self.data.qacc[:] = qacc
        mujoco.mj_inverse(self.model, self.data)
        return self.data.qfrc_inverse.copy()

    def brake_torque(self):
        """The safe stop: qdd = -lam qd with the largest lam within the limits (at most half
        the speed per tick), then, once slow, a critically damped hold where it got slow."""
        q, qd = self.q(), self.qd()
        if self.hold_at is None and np.all(np.abs(qd) < HOLD_SPEED):
            self.hold_at = q
        if self.hold_at is not None:
            w = 2 * np.pi * HOLD_HZ
            return np.clip(self.inverse(-w * w * (q - self.hold_at) - 2 * w * qd),
                           -self.tau_max, self.tau_max)
        t0 = self.inverse(np.zeros(self.n))
        slope = self.inverse(-qd) - t0  # the torque is t0 + lam * slope
        lam = 0.5 / self.dt
        for t, a, hi in zip(t0, slope, self.tau_max):
            if a > 0:
                lam = min(lam, (hi - t) / a)
            elif a < 0:
                lam = min(lam, (-hi - t) / a)
        return np.clip(t0 + max(lam, 0.0) * slope, -self.tau_max, self.tau_max)


# ---- The ports (PROTOCOL.md, "Services") -----------------------------------------------


class Ports:
    """The plant's ports on `{instance}/tol/...`, opened with exactly the project's QoS."""

    def __init__(self, instance):
        config_file = os.environ.get("TOL_IOX2_CONFIG")
        builder = iox2.NodeBuilder.new().signal_handling_mode(iox2.SignalHandlingMode.Disabled)
        if config_file:
            builder = builder.config(iox2.config.from_file(iox2.FilePath.new(config_file)))
        node = builder.create(iox2.ServiceType.Ipc)
        self.node = node

        def name(suffix):
            return iox2.ServiceName.new(f"{instance}/{suffix}")

        def pubsub(suffix, payload, history, buffer, subscribers, nodes):
            return (node.service_builder(name(suffix)).publish_subscribe(payload)
                    .enable_safe_overflow(True).history_size(history)
                    .subscriber_max_buffer_size(buffer).subscriber_max_borrowed_samples(1)
                    .max_publishers(1).max_subscribers(subscribers).max_nodes(nodes)
                    .open_or_create())

        def event(suffix):
            return (node.service_builder(name(suffix)).event().max_notifiers(4)
                    .max_listeners(4).max_nodes(8).event_id_max_value(7).disable_deadline()
                    .disable_notifier_created_event().disable_notifier_dropped_event()
                    .disable_notifier_dead_event().open_or_create())

        self.state = (pubsub("tol/state", StateSample, 1, 1, 1, 8)
                      .publisher_builder().max_loaned_samples(1).create())
        self.observe = (pubsub("tol/observe/state", StateSample, 1, 1, 16, 18)
                        .publisher_builder().max_loaned_samples(1).create())
        self.command = pubsub("tol/command", TorqueCommand, 0, 1, 2, 8).subscriber_builder().create()
        self.trial = (node.service_builder(name("tol/trial"))
                      .request_response(TrialRequest, TrialResponse)
                      .enable_safe_overflow_for_requests(True)
                      .enable_safe_overflow_for_responses(True)
                      .enable_fire_and_forget_requests(False)
                      .max_active_requests_per_client(2).max_loaned_requests(1)
                      .max_response_buffer_size(2)
                      .max_borrowed_responses_per_pending_response(1)
                      .max_servers(1).max_clients(4).max_nodes(8)
                      .open_or_create().server_builder().create())
        self.wake_controller = (event("tol/wake/controller").notifier_builder()
                                .default_event_id(EVENT_STATE).create())
        self.wake_me = event("tol/wake/plant").listener_builder().create()

    def publish_state(self, sample):
        self.state.send_copy(sample)
        self.observe.send_copy(sample)
        self.wake_controller.notify_with_custom_event_id(EVENT_STATE)

    def newest_command(self):
        """Every queued command received, each released before the next; the newest."""
        newest = None
        while (sample := self.command.receive()) is not None:
            newest = TorqueCommand.from_buffer_copy(sample.payload().contents)
            sample.delete()
        return newest

    def next_request(self):
        """The next trial request, `(active, request)`, or None."""
        active = self.trial.receive()
        if active is None:
            return None
        return active, TrialRequest.from_buffer_copy(active.payload().contents)

    def answer(self, active, response):
        active.send_copy(response)
        active.delete()

    def wait(self, seconds):
        """Sleeps until a command or request is announced, at most `seconds` (and 1 ms)."""
        try:
            self.wake_me.timed_wait(iox2.Duration.from_micros(int(1e6 * min(seconds, 1e-3))))
        except iox2.ListenerWaitError:
            pass  # a signal: the loop looks at its flag


# ---- The plant (PROTOCOL.md, "Trial requests", "The tick") ------------------------------


class Plant:
    def __init__(self, args, robot, ports):
        self.args, self.robot, self.ports = args, robot, ports
        self.n = robot.n
        self.trial = 0
        self.reset_done = self.running = self.fault = False
        self.stopping = None  # why the safe stop is latched: "stop", "watchdog", ...
        self.seq = 0
        self.ticks = 0
        self.tau = np.zeros(self.n)  # the last valid command's torques
        self.misses = 0
        self.late = self.refused = self.overruns = 0
        self.stops = []
        self.shutdown = False
        self.interrupted = False
        self.last_publish = time.monotonic()
        self.sample = self.measure(0, np.zeros(self.n))

    def measure(self, flags, applied):
        s = StateSample(seq=self.seq, trial=self.trial, joint_count=self.n,
                        actuator_count=self.n, flags=flags, plant_time=self.ticks * self.robot.dt,
                        late_commands=self.late, refused_commands=self.refused)
        s.q[: self.n], s.qd[: self.n] = self.robot.q(), self.robot.qd()
        s.tau_applied[: self.n] = applied
        if self.stopping == "watchdog":
            s.flags |= FLAG_WATCHDOG
        return s

    def publish(self):
        self.ports.publish_state(self.sample)
        self.last_publish = time.monotonic()

    def respond(self, request, code=ERR_NONE, plant_time=None):
        return TrialResponse(id=request.id, kind=request.kind, accepted=int(code == ERR_NONE),
                             trial=request.trial, error_code=code,
                             plant_time=self.ticks * self.robot.dt if plant_time is None
                             else plant_time)

    def handle(self, r):
        """One trial request: its response and what the loop does next."""
        if r.kind == REQ_RESET:
            return self.reset(r), None
        if r.kind == REQ_START:
            if not self.reset_done or r.trial != self.trial or self.fault:
                return self.respond(r, ERR_REFUSED), None
            if self.running:
                return self.respond(r), None
            self.running = True
            self.sample = self.measure(0, np.zeros(self.n))  # tick 0: the last sample's seq
            return self.respond(r), "started"
        if r.kind == REQ_STOP:
            if self.running and not self.robot.at_rest():
                self.stopping = self.stopping or "stop"
                return None, "brake"  # answered once at rest
            self.running = False
            return self.respond(r), None
        if r.kind == REQ_SHUTDOWN:
            if self.running and not self.robot.at_rest():
                self.stopping = self.stopping or "shutdown"
            return self.respond(r), "shutdown"
        return self.respond(r, ERR_UNKNOWN_KIND), None

    def reset(self, r):
        n = r.joint_count
        if n > MAX_JOINTS or r.fingerprint_count not in (0, 4):
            return self.respond(r, ERR_COUNT_OUT_OF_RANGE)
        q0, qd0 = np.array(r.q0[:n]), np.array(r.qd0[:n])
        if not (np.all(np.isfinite(q0)) and np.all(np.isfinite(qd0))):
            return self.respond(r, ERR_NON_FINITE)
        if n != self.n:
            return self.respond(r, ERR_LENGTH_MISMATCH)
        lo, hi = self.robot.model.jnt_range.T
        limited = self.robot.model.jnt_limited.astype(bool)
        outside = limited & ((q0 < lo) | (q0 > hi))
        if np.any(np.abs(qd0) > 1e-9) or np.any(outside):
            return self.respond(r, ERR_REFUSED)
        self.robot.reset(q0)  # a simulator sets its state; a robot would move there
        self.trial, self.ticks, self.misses = r.trial, 0, 0
        self.tau = np.zeros(self.n)
        self.reset_done, self.running, self.fault, self.stopping = True, False, False, None
        return self.respond(r, plant_time=0.0)

    def serve(self):
        """Serves the waiting trial requests; a start publishes tick 0, a stop brakes first."""
        served, started = 0, False
        while not self.shutdown and (got := self.ports.next_request()) is not None:
            active, request = got
            response, effect = self.handle(request)
            if effect == "brake":
                at_rest = self.brake_to_rest()
                response = self.respond(request, ERR_NONE if at_rest else ERR_STOP_FAILED,
                                        plant_time=self.sample.plant_time)
            self.ports.answer(active, response)
            served += 1
            started |= effect == "started"
            self.shutdown |= effect == "shutdown"
        if served:
            self.ports.wake_controller.notify_with_custom_event_id(EVENT_TRIAL_RESPONSE)
        if started and self.running:
            self.publish()
        return started

    def tick(self, cmd, fresh):
        """One tick with `cmd` (the newest command of the trial, or None)."""
        flags = 0
        if self.stopping is None:
            flags |= self.take(cmd, fresh)
            if self.misses >= self.args.watchdog_ticks:
                self.stopping = "watchdog"
        braking = self.stopping is not None or self.misses > self.args.hold_ticks
        tau = self.robot.brake_torque() if braking else self.tau
        flags |= FLAG_STOPPING if braking else 0
        applied, saturated, ok = self.robot.step(tau)
        if not ok:
            # The last good state once more, flagged, under the next seq; hold until a reset.
            self.fault, self.running = True, False
            self.seq += 1
            self.sample.seq, self.sample.flags = self.seq, self.sample.flags | FLAG_FAULT
            print(f"mujoco_plant: trial {self.trial}: the simulation diverged; holding",
                  file=sys.stderr)
            return
        self.seq += 1
        self.ticks += 1
        self.sample = self.measure(flags | (FLAG_SATURATED if saturated else 0), applied)

    def take(self, cmd, fresh):
        """Takes `cmd` if it is valid; the sample's flags for it."""
        if cmd is None:
            self.late += 1
            self.misses += 1
            return FLAG_LATE
        tau = np.array(cmd.tau[: min(cmd.actuator_count, MAX_JOINTS)])
        if cmd.actuator_count != self.n or not np.all(np.isfinite(tau)):
            self.refused += 1
            self.misses += 1
            return FLAG_REFUSED
        self.tau, self.misses, self.robot.hold_at = tau, 0, None
        if not fresh:
            self.late += 1
            return FLAG_LATE
        return 0

    def brake_to_rest(self):
        """The latched safe stop: brake ticks, each published (paced in realtime), until at
        rest; then hold (not ticking) until the next reset. Whether it came to rest."""
        speed = float(np.max(np.abs(self.robot.qd())))
        deadline, ticks = self.last_publish, 0
        while self.running and not self.robot.at_rest() and ticks < MAX_BRAKE_TICKS:
            if self.args.mode == "realtime":
                deadline = max(deadline + self.robot.dt, time.monotonic())
                sleep_until(deadline)
            self.tick(None, False)
            self.publish()
            ticks += 1
        at_rest = self.robot.at_rest() and not self.fault
        self.running = False
        self.stops.append((self.trial, self.stopping, round(speed, 4), ticks, at_rest))
        return at_rest


def sleep_until(t):
    while (left := t - time.monotonic()) > 0:
        if left > 2e-4:
            time.sleep(min(left - 1e-4, 1e-4))


# ---- The loops (PROTOCOL.md, "Lockstep", "Realtime") ----------------------------------


def run_lockstep(plant):
    ports, args = plant.ports, plant.args
    while not plant.shutdown and not plant.interrupted:
        plant.serve()
        if plant.shutdown:
            break
        if not plant.running:
            ports.wait(0.01)
            continue
        since = time.monotonic() - plant.last_publish
        if since >= args.peer_timeout:
            print(f"mujoco_plant: watchdog: no command for {args.peer_timeout} s in trial "
                  f"{plant.trial}; braking to rest", file=sys.stderr)
            plant.stopping = "watchdog"
            plant.brake_to_rest()
            continue
        cmd = ports.newest_command()
        if cmd is None:
            ports.wait(args.peer_timeout - since)
        elif cmd.trial == plant.trial and cmd.state_seq == plant.sample.seq:
            plant.tick(cmd, True)
            plant.publish()


def run_realtime(plant):
    ports, args, dt = plant.ports, plant.args, plant.robot.dt
    while not plant.shutdown and not plant.interrupted:
        if not plant.running:
            plant.serve()
            if not plant.running and not plant.shutdown:
                ports.wait(0.01)
            continue
        deadline = plant.last_publish + dt  # tick 0 just went out: tick 1 is due a period on
        while plant.running and not plant.interrupted and await_tick(plant, deadline):
            plant.publish()
            if plant.stopping == "watchdog":
                print(f"mujoco_plant: watchdog: no valid command for {args.watchdog_ticks} "
                      f"ticks in trial {plant.trial}; braking to rest", file=sys.stderr)
                plant.brake_to_rest()
            deadline += dt
            behind = int((time.monotonic() - deadline) / dt)
            if behind > 0:  # descheduled: the missed deadlines are skipped, not caught up
                plant.overruns += behind
                deadline += behind * dt


def await_tick(plant, deadline):
    """Until `deadline`: the fresh command is applied as it arrives (its sample goes out at
    the deadline), the newest late one kept, trial requests served. Whether the tick is
    computed (False: a request stopped the trial, started another or shut down)."""
    late, staged = None, False
    while (now := time.monotonic()) < deadline:
        cmd = plant.ports.newest_command()
        if cmd is not None and cmd.trial == plant.trial and not staged:
            seq = plant.sample.seq
            if cmd.state_seq == seq:
                plant.tick(cmd, True)
                staged = True
            elif seq - plant.args.max_late_ticks <= cmd.state_seq < seq:
                late = cmd
        if not staged and plant.ports.trial.has_requests:
            if plant.serve() or not plant.running or plant.shutdown:
                return False
        if deadline - now > 2e-4:
            time.sleep(1e-4)
    if not staged:
        plant.tick(late, False)
    return True


def add_model_options(p):
    """The options that make the robot (shared with mujoco_optimum.py)."""
    repo = Path(__file__).resolve().parents[2]
    p.add_argument("--model", type=Path, default=repo / "assets/urdf/ur5e.urdf",
                   help="URDF or MJCF file of the robot")
    p.add_argument("--payload", type=float, nargs=4, metavar=("MASS", "X", "Y", "Z"),
                   help="a point mass, kg, at (X, Y, Z) m in --payload-body's frame")
    p.add_argument("--payload-body", default="tool0", help="the body carrying the payload")
    p.add_argument("--armature", help="joint armature, kg m^2 (one value or one per joint)")
    p.add_argument("--damping", help="joint damping, N m s/rad (one value or one per joint)")
    p.add_argument("--frictionloss", help="joint dry friction, N m (one value or one per joint)")
    p.add_argument("--scale-links", type=int, metavar="SEED",
                   help="scale each link's mass and inertia by factors in [0.8, 1.2] from SEED")
    p.add_argument("--tau-max", help="torque limits, N m (default: the model's)")


def parse_args():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_model_options(p)
    p.add_argument("--instance", default="tol", help="the controller's --instance")
    p.add_argument("--mode", choices=["lockstep", "realtime"], default="realtime")
    p.add_argument("--rate", type=float, default=1000.0, help="tick rate, Hz (loop.rate_hz)")
    p.add_argument("--substeps", type=int, default=1, help="MuJoCo steps per tick")
    p.add_argument("--integrator", default="rk4", choices=["rk4", "euler", "implicitfast",
                                                           "implicit"])
    p.add_argument("--hold-ticks", type=int, default=2, help="realtime: loop.hold_ticks")
    p.add_argument("--watchdog-ticks", type=int, default=20, help="realtime: loop.watchdog_ticks")
    p.add_argument("--max-late-ticks", type=int, default=2, help="realtime: bridge.max_late_ticks")
    p.add_argument("--peer-timeout", type=float, default=2.0,
                   help="lockstep watchdog, s (ipc.peer_timeout_s)")
    p.add_argument("--rt-priority", type=int, default=0,
                   help="SCHED_FIFO priority (1..99, needs CAP_SYS_NICE); 0: normal")
    return p.parse_args()


def main():
    args = parse_args()
    robot = Robot(args)
    plant = Plant(args, robot, Ports(args.instance))

    def on_signal(signum, _frame):
        plant.interrupted = True

    for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        signal.signal(s, on_signal)
    if args.rt_priority > 0:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(args.rt_priority))
        except OSError as e:
            raise SystemExit(f"mujoco_plant: --rt-priority {args.rt_priority}: {e}")
    print(f"mujoco_plant: {args.model.name}, {robot.n} joints, total mass "
          f"{robot.model.body_mass.sum():.3f} kg, torque limits {robot.tau_max.tolist()}, "
          f"{args.mode} at {args.rate:g} Hz on instance `{args.instance}`", file=sys.stderr,
          flush=True)
    (run_lockstep if args.mode == "lockstep" else run_realtime)(plant)
    if plant.running and (plant.stopping or not robot.at_rest()):
        plant.stopping = plant.stopping or ("shutdown" if plant.shutdown else "signal")
        plant.brake_to_rest()
    print(f"mujoco_plant: {'shutdown' if plant.shutdown else 'signal'}; seq {plant.seq}, late "
          f"{plant.late}, refused {plant.refused}, overruns {plant.overruns}, stops "
          f"(trial, cause, from rad/s, ticks, at rest) {plant.stops}", file=sys.stderr)
    return 0 if plant.shutdown else 130


if __name__ == "__main__":
    sys.exit(main())
