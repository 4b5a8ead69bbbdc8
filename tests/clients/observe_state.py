#!/usr/bin/env python3
"""Prints the live state of a running plant: an example observer of the tol services.

Observers subscribe to `{instance}/tol/observe/state`, where the plant publishes every
sample again (the loop's own `tol/state` has room for the controller only). An observer
*opens* the service, never creates it: the plant creates it with the project's QoS.

    pip install iceoryx2==0.10.0
    python3 tests/clients/observe_state.py --instance tol --count 10

Prints one line per sample (sequence number, trial, plant time, first joints' q and qd)
and exits 0 after `--count` samples; exits 1 with a message if no plant publishes within
`--timeout` seconds. The payload layout mirrors `common::messages::StateSample` (its
`#[type_name("tol::StateSample.v1")]`, `#[repr(C)]`, 336 bytes); iceoryx2 refuses a
mismatched type, so a layout change on either side fails loudly instead of misreading.
"""

import argparse
import ctypes
import sys
import time

import iceoryx2 as iox2

MAX_JOINTS = 12
MAX_ACTUATORS = 12


class StateSample(ctypes.Structure):
    """`common::messages::StateSample` (tol::StateSample.v1)."""

    _fields_ = [
        ("seq", ctypes.c_uint64),
        ("trial", ctypes.c_uint32),
        ("joint_count", ctypes.c_uint32),
        ("actuator_count", ctypes.c_uint32),
        ("flags", ctypes.c_uint32),
        ("plant_time", ctypes.c_double),
        ("q", ctypes.c_double * MAX_JOINTS),
        ("qd", ctypes.c_double * MAX_JOINTS),
        ("tau_applied", ctypes.c_double * MAX_ACTUATORS),
        ("late_commands", ctypes.c_uint64),
        ("refused_commands", ctypes.c_uint64),
    ]

    @staticmethod
    def type_name() -> str:
        """The name the Rust side registers the type under."""
        return "tol::StateSample.v1"


assert ctypes.sizeof(StateSample) == 336, ctypes.sizeof(StateSample)


def open_service(node, name, timeout_s):
    """Opens the observe service, waiting for the plant to create it."""
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            return node.service_builder(name).publish_subscribe(StateSample).open()
        except iox2.PublishSubscribeOpenError as e:
            if time.monotonic() >= deadline:
                raise SystemExit(f"observe_state: cannot open {name}: {e} (is a plant running?)")
            time.sleep(0.05)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--instance", default="tol", help="the instance name (ipc.instance)")
    parser.add_argument("--count", type=int, default=10, help="samples to print, then exit")
    parser.add_argument("--timeout", type=float, default=10.0, help="seconds to wait for samples")
    args = parser.parse_args()

    iox2.set_log_level_from_env_or(iox2.LogLevel.Error)
    node = iox2.NodeBuilder.new().create(iox2.ServiceType.Ipc)
    name = iox2.ServiceName.new(f"{args.instance}/tol/observe/state")
    service = open_service(node, name, args.timeout)
    subscriber = service.subscriber_builder().create()

    printed = 0
    last_seq = None
    deadline = time.monotonic() + args.timeout
    while printed < args.count:
        sample = subscriber.receive()
        if sample is None:
            if time.monotonic() >= deadline:
                print(
                    f"observe_state: only {printed} of {args.count} samples within {args.timeout} s",
                    file=sys.stderr,
                )
                return 1
            time.sleep(0.0005)
            continue
        s = sample.payload().contents
        seq, trial, t, n = s.seq, s.trial, s.plant_time, s.joint_count
        q = list(s.q[: min(n, 3)])
        qd = list(s.qd[: min(n, 3)])
        sample.delete()  # hand the sample back at once: the service lends one at a time
        if seq == last_seq:
            continue
        last_seq = seq
        qs = " ".join(f"{v:+.6f}" for v in q)
        qds = " ".join(f"{v:+.6f}" for v in qd)
        print(f"seq {seq} trial {trial} t {t:.4f} s joints {n} q [{qs}] qd [{qds}]", flush=True)
        printed += 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
