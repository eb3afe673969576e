"""The nodes' callbacks alone, in-process, no executor and no subscriber: what the controller
does per joint state beyond what the bare relay does.

Run: ``python -m benchmarks.callbacks [--json FILE]``. A ControllerNode (``loop_mode:
on_state``, 1 kHz design, the repository's config) and a RelayNode are built in this process;
each callback is called directly with a prepared message, so the figures are the Python work
per message (the rmw write of the publish included; with no subscriber matched, nothing is
sent), without the executor's take/dispatch and without DDS delivery:

* controller ``_on_joint_state`` (joint lookup by name, checks, stamp label, the LQ servo
  step, the supervisor's checks, the publish) against relay ``_on_joint_state`` (stamp label,
  publish);
* controller ``_on_zmp`` (x read from the raw CDR bytes) against rclpy's
  ``deserialize_message`` of the same PointStamped (what a typed subscription pays);
* controller ``_publish_diagnostics`` (2 Hz by default).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def _per_call(call, number: int, repeats: int) -> tuple[float, float]:
    """(median, best) seconds per call: benchmarks.offline's timer."""
    from benchmarks.offline import _time

    return _time(call, repeats, number)


def run(number: int = 20_000, repeats: int = 5) -> dict:
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    os.environ.setdefault("ROS_DOMAIN_ID", "79")
    import rclpy
    from geometry_msgs.msg import PointStamped
    from rclpy.serialization import deserialize_message, serialize_message
    from sensor_msgs.msg import JointState

    from benchmarks.loop import write_overlay
    from benchmarks.relay import RelayNode
    from zmp_balance.nodes.controller import ControllerNode

    overlay = write_overlay(Path(tempfile.mkdtemp(prefix="zmp_callbacks_")) / "overlay.yaml",
                            {"controller": {"loop_mode": "on_state", "control_rate_hz": 1000.0}})
    context = rclpy.Context()
    rclpy.init(context=context, args=[
        "--ros-args", "--params-file", str(REPO / "config" / "zmp_balance.yaml"),
        "--params-file", str(overlay), "--log-level", "error"])
    try:
        controller = ControllerNode(context=context)
        controller.setup()
        relay = RelayNode(context=context)
        relay.setup()
        js = JointState()
        js.header.stamp.sec, js.header.stamp.nanosec = 1_797_286_338, 123_456_789
        js.name = ["ankle_pitch", "waist_pitch"]
        js.position, js.velocity = [0.01, -0.02], [0.1, -0.2]
        zmp = PointStamped()
        zmp.header.frame_id = "base_footprint"
        zmp.point.x = 0.01
        raw_zmp = serialize_message(zmp)
        controller._on_zmp(raw_zmp)
        controller._on_joint_state(js)
        rows = {}

        def keep_fresh():
            controller._on_zmp(raw_zmp)  # keeps the supervisor out of safe mode
            controller._on_joint_state(js)

        rows["controller_on_joint_state_plus_zmp"] = _per_call(keep_fresh, number, repeats)
        rows["controller_on_zmp_raw"] = _per_call(lambda: controller._on_zmp(raw_zmp), number,
                                                  repeats)
        rows["relay_on_joint_state"] = _per_call(lambda: relay._on_joint_state(js), number,
                                                 repeats)
        rows["deserialize_point_stamped"] = _per_call(
            lambda: deserialize_message(raw_zmp, PointStamped), number, repeats)
        raw_js = serialize_message(js)
        rows["deserialize_joint_state"] = _per_call(
            lambda: deserialize_message(raw_js, JointState), number, repeats)
        rows["controller_publish_diagnostics"] = _per_call(controller._publish_diagnostics,
                                                           max(100, number // 100), repeats)
        mode = controller._sup.mode.value
        controller.destroy_node()
        relay.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)
    return {"mode_during_run": mode, "number": number, "repeats": repeats,
            "rows": {k: {"median_s": v[0], "best_s": v[1]} for k, v in rows.items()}}


LABELS = {
    "controller_on_joint_state_plus_zmp": "controller: _on_zmp (raw) + _on_joint_state "
                                          "(servo step, checks, publish)",
    "relay_on_joint_state": "relay: _on_joint_state (label, publish)",
    "controller_on_zmp_raw": "controller: _on_zmp alone (x from the CDR bytes)",
    "deserialize_point_stamped": "rclpy deserialize_message(PointStamped) (a typed "
                                 "subscription's cost)",
    "deserialize_joint_state": "rclpy deserialize_message(JointState) (paid by controller "
                               "and relay alike)",
    "controller_publish_diagnostics": "controller: _publish_diagnostics (2 Hz)",
}


def markdown(results: dict) -> str:
    lines = ["| callback, in-process, no subscriber | median (best) µs |", "| --- | --- |"]
    for key, label in LABELS.items():
        r = results["rows"][key]
        lines.append(f"| {label} | {r['median_s'] * 1e6:.1f} ({r['best_s'] * 1e6:.1f}) |")
    c = results["rows"]["controller_on_joint_state_plus_zmp"]["median_s"]
    b = results["rows"]["relay_on_joint_state"]["median_s"]
    lines.append(f"\nThe controller's Python work per period is {c * 1e6:.1f} µs against the "
                 f"relay's {b * 1e6:.1f} µs ({c / b:.2f}x); supervisor mode during the run: "
                 f"{results['mode_during_run']}.")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.callbacks",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("--json", metavar="FILE")
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args(argv)
    results = run(number=4000 if args.quick else 20_000, repeats=3 if args.quick else 5)
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=2) + "\n")
    print(markdown(results))
    return 0


if __name__ == "__main__":
    sys.exit(main())
