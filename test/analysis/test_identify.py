"""``zmp_analysis identify``: the drives' bandwidth, damping, delay and offset fitted to
recordings made without the code under test (scipy.signal.lsim and solve_ivp of known drives,
the project's own simulated drives), read from MCAP (rclpy's CDR) and CSV, printed as the
controller's servo.* YAML; refusals and bad input exit 2 with one line."""

from __future__ import annotations

import csv
import itertools
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import drive_recordings as dr
import numpy as np
import pytest
import yaml
from scipy.integrate import solve_ivp

from zmp_balance.analysis.cli import main
from zmp_balance.analysis.identify import (
    DriveLog,
    IdentificationError,
    fit_drive,
    identify,
    simulate_drive,
)
from zmp_balance.config import controller_config, load_parameter_file, plant_config
from zmp_balance.plants.plant import make_plant

REPO = Path(__file__).resolve().parents[2]
DELAY = 30 * dr.TICK  # the synthetic drives' delay: 3 ms
POSITION_STD, VELOCITY_STD = 1e-4, 5e-3  # rad, rad/s: an encoder's and a differentiated rate


def fit(interface: str, rec: dr.Recording, model: str = "linear"):
    return fit_drive(interface, rec.state_time, rec.position, rec.velocity, rec.command_time,
                     rec.command, model)


# --------------------------------------------------------------------------------------------
# The model, against lsim


@pytest.mark.parametrize("interface", ["position", "velocity"])
@pytest.mark.parametrize("model", ["linear", "hold"])
@pytest.mark.parametrize("jitter", [0, 15])
def test_the_simulated_model_is_lsim_of_the_transfer_function(interface, model, jitter):
    """The fit's simulation (exact integration of the rebuilt setpoint) against lsim on a
    0.1 ms grid: a step and a sine, 3 ms delay, 2 mrad offset, commands and joint states on a
    2 ms clock or each up to 1.5 ms late (commands inside the fit's grid cells, states between
    its points): the same to rounding."""
    command = dr.step(1.0, 0.3, 0.05) + dr.chirp(1.0, 1.0, 10.0, 0.02)
    offset = 0.002 if interface == "position" else 0.0
    rec = dr.record(interface, 9.0, 0.45, command, offset=offset, model=model, jitter=jitter)
    start = [rec.position[0], rec.velocity[0]] if interface == "position" else [rec.velocity[0]]
    got = simulate_drive(interface, 9.0, 0.45, rec.state_time, start, rec.command_time,
                         rec.command, DELAY, offset, model)
    want = rec.position if interface == "position" else rec.velocity
    assert np.max(np.abs(got - want)) < 1e-10 * np.max(np.abs(want))


# --------------------------------------------------------------------------------------------
# Known drives, with noise: a step and a chirp on each interface

# Tolerances: 4 standard deviations of each estimate over 30 seeds of the same recording
# (measured). The fit's own standard errors agreed with that spread within 25 % (the spread of
# 30 seeds is itself uncertain by 13 %), and the mean errors were within their own
# uncertainty (spread / sqrt(30)): no bias. The step's information sits in its transient, the
# chirp's in every cycle near the bandwidth, so the chirp is 3-5 times tighter.
CASES = {
    # name: interface, f [Hz], zeta, command, setpoint, offset [rad], tolerances (f, zeta,
    # delay [s], offset [rad])
    "position step": ("position", 8.0, 0.55, dr.step(2.0, 0.5, 0.05), "linear", 0.004,
                      (0.045, 0.003, 1.7e-4, 1.4e-5)),
    "position chirp": ("position", 8.0, 0.55, dr.chirp(4.0, 0.5, 20.0, 0.02), "hold", 0.004,
                       (0.012, 8e-4, 4e-5, 1.1e-5)),
    "velocity step": ("velocity", 15.0, None, dr.step(2.0, 0.5, 0.5), "hold", None,
                      (0.7, None, 3.5e-4, None)),
    "velocity chirp": ("velocity", 15.0, None, dr.chirp(4.0, 0.5, 40.0, 0.3), "linear", None,
                       (0.14, None, 5.5e-5, None)),
}


@pytest.mark.parametrize("name", list(CASES))
def test_a_known_drive_is_identified_within_its_noise(name):
    interface, f, zeta, command, model, offset, tol = CASES[name]
    rec = dr.record(interface, f, zeta or 1.0, command, offset=offset or 0.0, model=model,
                    position_std=POSITION_STD, velocity_std=VELOCITY_STD, seed=7)
    got = fit(interface, rec, model)
    assert got.bandwidth_hz == pytest.approx(f, abs=tol[0])
    assert got.delay == pytest.approx(DELAY, abs=tol[2])
    if interface == "position":
        assert got.damping_ratio == pytest.approx(zeta, abs=tol[1])
        assert got.offset == pytest.approx(offset, abs=tol[3])
    else:
        assert got.damping_ratio is None and got.offset is None
    # The residual is the noise: its rms within 4 standard deviations of a sample standard
    # deviation of n draws (relative 1/sqrt(2n): 2.2 % for 1000 samples), and R^2 ~ 1.
    std = POSITION_STD if interface == "position" else VELOCITY_STD
    assert got.rms_residual == pytest.approx(std, rel=4.0 / math.sqrt(2.0 * got.samples))
    assert got.r_squared > 0.999


LOADED = (5.0, 0.7, -3.0)  # Hz, -, rad/s^2 (the load torque over the inertia): 3.0 mrad off


def loaded_drive_recording(seed: int) -> dr.Recording:
    """θ̈ = ω²(r − θ) − 2ζωθ̇ + L, solved by solve_ivp through a 40 mrad step (linear over
    2 ms, 3 ms late), starting at rest at its standing error; seeded noise."""
    f, zeta, load = LOADED
    w = 2.0 * math.pi * f
    command = dr.step(2.0, 0.5, 0.04)
    tc = np.arange(len(command)) * 20 * dr.TICK

    def rhs(t, x):
        r = float(np.interp(t - DELAY, tc, command))
        return [x[1], w * w * (r - x[0]) - 2.0 * zeta * w * x[1] + load]

    ts = tc.copy()
    # Integrated piecewise between the setpoint's kinks.
    ramp = int(np.flatnonzero(np.diff(command))[0])
    ends = [0.0, tc[ramp] + DELAY, tc[ramp + 1] + DELAY, ts[-1]]
    x, pos, vel = np.array([load / (w * w), 0.0]), [], []
    for a, b in itertools.pairwise(ends):
        inside = ts[(ts >= a) & (ts < b)]
        sol = solve_ivp(rhs, (a, b), x, t_eval=np.append(inside, b), rtol=1e-11, atol=1e-13,
                        method="DOP853")
        pos += list(sol.y[0, :-1])
        vel += list(sol.y[1, :-1])
        x = sol.y[:, -1]
    pos.append(x[0])
    vel.append(x[1])
    rng = np.random.default_rng(seed)
    return dr.Recording(ts, np.array(pos) + rng.normal(0, POSITION_STD, len(ts)),
                        np.array(vel) + rng.normal(0, VELOCITY_STD, len(ts)), tc, command)


def test_a_gravity_load_is_the_position_offset_load_over_kp():
    """A constant load on the PD drive (solve_ivp, not the model's offset input): the fit's
    offset is L/ω² (= load/k_p), the rest as without a load."""
    f, zeta, load = LOADED
    w = 2.0 * math.pi * f
    rec = loaded_drive_recording(3)
    got = fit("position", rec)
    # Tolerances: 4 sigma over 30 seeds of this recording (measured; mean errors within their
    # own uncertainty).
    assert got.offset == pytest.approx(load / (w * w), abs=1.4e-5)
    assert got.bandwidth_hz == pytest.approx(f, abs=0.05)
    assert got.damping_ratio == pytest.approx(zeta, abs=0.0045)
    assert got.delay == pytest.approx(DELAY, abs=3.6e-4)


# --------------------------------------------------------------------------------------------
# Refusals


def test_a_flat_setpoint_is_refused_in_one_line():
    rec = dr.record("position", 8.0, 0.55, np.full(1000, 0.1), position_std=POSITION_STD,
                    velocity_std=VELOCITY_STD)
    with pytest.raises(IdentificationError, match="flat setpoint") as error:
        fit("position", rec)
    assert "\n" not in str(error.value)


def test_a_recording_that_is_mostly_noise_is_refused():
    """A 0.2 mrad step under 1 mrad of noise: R^2 ~ 0.03."""
    rec = dr.record("position", 8.0, 0.55, dr.step(2.0, 0.5, 2e-4), position_std=1e-3,
                    velocity_std=VELOCITY_STD, seed=1)
    with pytest.raises(IdentificationError, match="poor fit, R\\^2"):
        fit("position", rec)


def test_a_setpoint_far_below_the_bandwidth_is_refused_as_ill_conditioned():
    """A 0.2 Hz sine on a 20 Hz drive: the joint follows it with a lag 2ζ/ω + τ, and the fit
    cannot tell ω, ζ and τ apart (R^2 is still ~1)."""
    t = np.arange(2000) * 20 * dr.TICK
    rec = dr.record("position", 20.0, 0.7, 0.05 * np.sin(2 * math.pi * 0.2 * t),
                    position_std=POSITION_STD, velocity_std=VELOCITY_STD, seed=2)
    with pytest.raises(IdentificationError, match="ill-conditioned"):
        fit("position", rec)


# --------------------------------------------------------------------------------------------
# The project's simulated drives


def midpoint_bandwidth(f: float, zeta: float, substep: float) -> tuple[float, float]:
    """The continuous (f, ζ) whose exact step is the plant's midpoint substep (module
    docstring of plants/point_mass.py: θ̈ at the state predicted half a substep ahead, held),
    from that substep's transition matrix on (θ − r, θ̇) with r held."""
    w = 2.0 * math.pi * f
    m = np.zeros((2, 2))
    for col, (e, v) in enumerate(np.eye(2)):
        b = -w * w * e - 2.0 * zeta * w * v
        a = -w * w * (e + 0.5 * substep * v) - 2.0 * zeta * w * (v + 0.5 * substep * b)
        m[:, col] = [e + substep * v + 0.5 * substep * substep * a, v + substep * a]
    s = np.log(np.linalg.eigvals(m).astype(complex)[0]) / substep
    return abs(s) / (2.0 * math.pi), -s.real / abs(s)


def plant_recording(interface: str, interpolation: str) -> tuple[DriveLog, float]:
    """The point-mass plant's servo drives (2 kHz physics), ankle 20 Hz and waist 12 Hz, ζ 0.7:
    a chirp on the ankle, a step on the waist, commands every 2 ms, the state sampled at each
    command (before it). Returns the log and the plant's substep [s]."""
    plant = make_plant(plant_config({
        "acceleration_limits": [1e4, 1e4], "physics_rate_hz": 2000.0, "command_timeout": 10.0,
        "command_interface": interface, "servo.bandwidth_hz": [20.0, 12.0],
        "servo.damping_ratio": 0.7, "servo.interpolation": interpolation}))
    size = 0.03 if interface == "position" else 0.3
    c1 = dr.chirp(3.0, 0.5, 40.0, size)
    c2 = dr.step(3.0, 0.5, size)
    tc = np.arange(len(c1)) * 20 * dr.TICK
    ts, pos, vel = [], [], []
    for k, t in enumerate(tc):
        plant.advance_to(t)
        sample = plant.sample()
        ts.append(plant.time)
        pos.append(sample.positions[:2])
        vel.append(sample.velocities[:2])
        plant.command([c1[k], c2[k]], t)
    log = DriveLog(("ankle_pitch", "waist_pitch"), np.array(ts), np.array(pos), np.array(vel),
                   tc, np.stack([c1, c2], axis=1))
    return log, plant.h / plant.drive.substeps(plant.h)


@pytest.mark.parametrize("interface", ["position", "velocity"])
def test_the_project_s_servo_plant_is_identified_to_its_integrator(interface):
    """Held setpoints: between commands the plant is exactly a linear discrete system, so
    the fit lands on the continuous drive whose exact substep is the plant's midpoint one:
    within 2e-4 of the configured f (the midpoint rule's (ω h)²/6) and, against that derived
    value, within 1e-5 (what is left: the input's path through the midpoint rule, measured
    3e-6)."""
    log, substep = plant_recording(interface, "hold")
    result = identify(log, interface, ["ankle", "waist"], "hold")
    for got, f in zip(result.fits, (20.0, 12.0), strict=True):
        if interface == "position":
            f_eff, zeta_eff = midpoint_bandwidth(f, 0.7, substep)
            assert got.damping_ratio == pytest.approx(zeta_eff, abs=1e-5)
            assert got.offset == pytest.approx(0.0, abs=1e-7)
        else:
            x = 2.0 * math.pi * f * substep  # θ̇ − w shrinks by 1 − x + x²/2 a substep
            f_eff = -math.log(1.0 - x + 0.5 * x * x) / substep / (2.0 * math.pi)
        assert got.bandwidth_hz == pytest.approx(f, rel=2e-4)
        assert got.bandwidth_hz == pytest.approx(f_eff, rel=1e-5)
        assert got.delay == pytest.approx(0.0, abs=1e-6)
        assert got.r_squared > 1.0 - 1e-8
    zeta = result.servo.damping_ratio
    assert result.servo.bandwidth_hz == (result.fits[0].bandwidth_hz,
                                         result.fits[1].bandwidth_hz)
    assert zeta is None if interface == "velocity" else zeta == pytest.approx(0.7, abs=1e-4)


def test_the_plant_s_linear_interpolation_is_one_command_period_of_delay():
    """Linear interpolation over the last arrival interval (2 ms) is the commands' linear
    interpolation delayed by 2 ms: the fit's delay, within 5 µs (the midpoint rule reads the
    moving setpoint half a substep ahead); f and ζ within 3e-4 of the configured ones
    (the rule's 1.6e-4 and the input's path, measured 9e-5)."""
    log, _ = plant_recording("position", "linear")
    result = identify(log, "position", ["ankle", "waist"], "linear")
    for got, f in zip(result.fits, (20.0, 12.0), strict=True):
        assert got.bandwidth_hz == pytest.approx(f, rel=3e-4)
        assert got.damping_ratio == pytest.approx(0.7, abs=2e-4)
        assert got.delay == pytest.approx(0.002, abs=5e-6)


# --------------------------------------------------------------------------------------------
# Recordings on disk and the command line

JOINT_STATE = "sensor_msgs/msg/JointState"
MULTI_ARRAY = "std_msgs/msg/Float64MultiArray"


def two_joint_recording(interface: str = "position") -> tuple[dr.Recording, dr.Recording]:
    """Position: an ankle (8 Hz, ζ 0.55, 4 mrad offset) with a chirp, a waist (5 Hz, ζ 0.8)
    with a step; velocity: chirps on a 15 Hz and a 10 Hz drive; all 3 ms late, noisy."""
    if interface == "position":
        ankle = dr.record("position", 8.0, 0.55, dr.chirp(3.0, 0.5, 20.0, 0.02), offset=0.004,
                          position_std=POSITION_STD, velocity_std=VELOCITY_STD, seed=11)
        waist = dr.record("position", 5.0, 0.8, dr.step(3.0, 0.5, 0.05),
                          position_std=POSITION_STD, velocity_std=VELOCITY_STD, seed=12)
    else:
        ankle = dr.record("velocity", 15.0, 1.0, dr.chirp(3.0, 0.5, 40.0, 0.3),
                          velocity_std=VELOCITY_STD, seed=11)
        waist = dr.record("velocity", 10.0, 1.0, dr.chirp(3.0, 0.5, 30.0, 0.3),
                          velocity_std=VELOCITY_STD, seed=12)
    return ankle, waist


def write_mcap(path: Path, recs: dict[str, dr.Recording], topic: str,
               as_commanded: bool = False, start_ns: int = 1_700_000_000_000_000_000) -> None:
    """joint_states (names in reverse order plus an uncommanded knee, or ``as_commanded``;
    header stamp at the sample, logged 0.3 ms later) and the command (``recs``' order, at its
    log time) as ros2 CDR in MCAP."""
    from mcap.writer import Writer
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    names = list(recs)
    first = recs[names[0]]
    with open(path, "wb") as stream:
        writer = Writer(stream)
        writer.start(profile="ros2", library="test_identify")
        schemas = {t: writer.register_schema(name=t, encoding="ros2msg", data=b"")
                   for t in (JOINT_STATE, MULTI_ARRAY)}
        states = writer.register_channel("/joint_states", "cdr", schemas[JOINT_STATE])
        commands = writer.register_channel(topic, "cdr", schemas[MULTI_ARRAY])
        events = []
        for i, t in enumerate(first.state_time):
            msg = JointState()
            stamp = start_ns + round(t * 1e9)
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp, 1_000_000_000)
            order = names if as_commanded else [*names[::-1], "knee"]
            msg.name = order
            msg.position = [float(recs[n].position[i]) if n in recs else 0.3 for n in order]
            msg.velocity = [float(recs[n].velocity[i]) if n in recs else 0.0 for n in order]
            events.append((stamp + 300_000, states, serialize_message(msg), stamp))
        for k, t in enumerate(first.command_time):
            msg = Float64MultiArray()
            msg.data = [float(recs[n].command[k]) for n in names]
            stamp = start_ns + round(t * 1e9)
            events.append((stamp, commands, serialize_message(msg), stamp))
        for seq, (log_ns, channel, data, publish_ns) in enumerate(sorted(events,
                                                                          key=lambda e: e[0])):
            writer.add_message(channel_id=channel, log_time=log_ns, data=data,
                               publish_time=publish_ns, sequence=seq)
        writer.finish()


def write_csv(path: Path, recs: dict[str, dr.Recording], state_every: int = 2) -> None:
    """One row per command; the joint state only every ``state_every``-th (empty cells)."""
    names = list(recs)
    first = recs[names[0]]
    with open(path, "w", newline="") as stream:
        out = csv.writer(stream)
        out.writerow(["t"] + [f"{n}.{kind}" for n in names
                              for kind in ("position", "velocity", "command", "effort")])
        for i, t in enumerate(first.command_time):
            row = [repr(float(t))]
            for n in names:
                r = recs[n]
                state = i % state_every == 0
                row += [repr(float(r.position[i])) if state else "",
                        repr(float(r.velocity[i])) if state else "",
                        repr(float(r.command[i])), "0"]
            out.writerow(row)


def run_json(capsys, *args: str) -> dict:
    code = main([*args, "--json"])
    out, err = capsys.readouterr()
    assert code == 0, err
    lines = out.strip().splitlines()
    assert len(lines) == 1, out
    return json.loads(lines[0])


def check_two_joints(payload: dict, interface: str = "position") -> None:
    ankle, waist = payload["joints"]
    assert (ankle["joint"], ankle["model_joint"]) == ("ankle_pitch", "ankle")
    assert (waist["joint"], waist["model_joint"]) == ("waist_pitch", "waist")
    # Tolerances: 4 sigma over 30 seeds of each joint's recording (measured).
    if interface == "position":
        assert ankle["bandwidth_hz"] == pytest.approx(8.0, abs=0.012)
        assert ankle["damping_ratio"] == pytest.approx(0.55, abs=0.0011)
        assert ankle["offset"] == pytest.approx(0.004, abs=1.1e-5)
        assert ankle["delay"] == pytest.approx(DELAY, abs=4e-5)
        assert waist["bandwidth_hz"] == pytest.approx(5.0, abs=0.047)
        assert waist["damping_ratio"] == pytest.approx(0.8, abs=0.0037)
        assert waist["delay"] == pytest.approx(DELAY, abs=3.6e-4)
        assert payload["servo"]["damping_ratio"] == pytest.approx(
            (ankle["damping_ratio"] + waist["damping_ratio"]) / 2, abs=1e-12)
    else:
        assert ankle["bandwidth_hz"] == pytest.approx(15.0, abs=0.13)
        assert ankle["delay"] == pytest.approx(DELAY, abs=7e-5)
        assert waist["bandwidth_hz"] == pytest.approx(10.0, abs=0.1)
        assert waist["delay"] == pytest.approx(DELAY, abs=8.5e-5)
        assert payload["servo"]["damping_ratio"] is None
    assert payload["servo"]["bandwidth_hz"] == [ankle["bandwidth_hz"], waist["bandwidth_hz"]]


def test_an_mcap_of_rclpy_cdr_is_read_back_by_the_command(tmp_path, capsys):
    ankle, waist = two_joint_recording()
    path = tmp_path / "drives.mcap"
    write_mcap(path, {"ankle_pitch": ankle, "waist_pitch": waist}, "/joint_position_command")
    payload = run_json(capsys, "identify", "--input", str(path), "--interface", "position",
                       "--joints", "ankle_pitch,waist_pitch")
    check_two_joints(payload)
    assert payload["source"] == str(path)
    assert "/joint_states: 1500 joint states, at their header stamps (received 0.3 ms later)" \
        in payload["notes"]
    # A recorder killed before it wrote the summary: the messages before the cut.
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(path.read_bytes()[:-200])
    again = run_json(capsys, "identify", "--input", str(cut), "--interface", "position",
                     "--joints", "ankle_pitch,waist_pitch")
    assert any(note.startswith("cut short or damaged") for note in again["notes"])
    assert again["servo"] == payload["servo"]


def test_an_mcap_directory_velocity_drives_a_named_topic_and_the_state_s_names(tmp_path,
                                                                              capsys):
    """A ros2 bag directory; the names from joint_states (which lists exactly the commanded
    joints, in the command's order); the command on a ros2_control controller's topic."""
    ankle, waist = two_joint_recording("velocity")
    bag = tmp_path / "bag"
    bag.mkdir()
    write_mcap(bag / "bag_0.mcap", {"ankle_pitch": ankle, "waist_pitch": waist},
               "/forward_velocity_controller/commands", as_commanded=True)
    payload = run_json(capsys, "identify", "--input", str(bag), "--interface", "velocity",
                       "--command-topic", "forward_velocity_controller/commands")
    check_two_joints(payload, "velocity")


def test_the_csv_path_with_states_at_half_the_command_rate(tmp_path, capsys):
    ankle, waist = two_joint_recording()
    path = tmp_path / "drives.csv"
    write_csv(path, {"ankle_pitch": ankle, "waist_pitch": waist})
    payload = run_json(capsys, "identify", "--input", str(path), "--interface", "position")
    check_two_joints(payload)


def test_the_yaml_is_the_controller_s_servo_parameters(tmp_path, capsys):
    ankle, waist = two_joint_recording()
    path = tmp_path / "drives.csv"
    write_csv(path, {"ankle_pitch": ankle, "waist_pitch": waist})
    assert main(["identify", "--input", str(path), "--interface", "position"]) == 0
    out, err = capsys.readouterr()
    # ζ 0.55 and 0.8: one warning line on stderr (and in the file), nothing else.
    assert len(err.splitlines()) == 1
    assert "identify: warning: the drives' damping ratios spread 0.55" in err
    assert "#   WARNING: the drives' damping ratios spread" in out
    servo = yaml.safe_load(out)["/**"]["ros__parameters"]["servo"]
    payload = run_json(capsys, "identify", "--input", str(path), "--interface", "position")
    # Printed to 4 (bandwidth) and 3 (damping) significant digits.
    assert servo["bandwidth_hz"] == pytest.approx(payload["servo"]["bandwidth_hz"], rel=1e-3)
    assert servo["damping_ratio"] == pytest.approx(payload["servo"]["damping_ratio"], abs=1e-3)
    value_lines = [line for line in out.splitlines() if line.lstrip().startswith(
        ("bandwidth_hz:", "damping_ratio:"))]
    assert len(value_lines) == 2 and all("#" in line for line in value_lines)
    assert "ankle_pitch" in value_lines[0] and "mean of" in value_lines[1]
    # The file is one the nodes load: servo.* reach the controller's configuration.
    params = tmp_path / "servo.yaml"
    params.write_text(out)
    config = controller_config(load_parameter_file(params, "controller"))
    assert config.output.bandwidth_hz == tuple(servo["bandwidth_hz"])
    assert config.output.damping_ratio == servo["damping_ratio"]


def test_joint_groups_from_params_get_the_harmonic_mean(tmp_path, capsys):
    """Both ankles (8 and 10 Hz) and both hips (5 Hz), the command's order from the params'
    joint_names; the ankle value is 2/(1/8 + 1/10) = 8.89 Hz, with a warning (25 % apart)."""
    recs = {
        "l_ankle": dr.record("position", 8.0, 0.6, dr.chirp(3.0, 0.5, 20.0, 0.02), seed=1,
                             position_std=POSITION_STD, velocity_std=VELOCITY_STD),
        "r_ankle": dr.record("position", 10.0, 0.6, dr.chirp(3.0, 0.5, 20.0, 0.02), seed=2,
                             position_std=POSITION_STD, velocity_std=VELOCITY_STD),
        "l_hip": dr.record("position", 5.0, 0.8, dr.chirp(3.0, 0.5, 15.0, 0.02), seed=3,
                           position_std=POSITION_STD, velocity_std=VELOCITY_STD),
        "r_hip": dr.record("position", 5.0, 0.8, dr.chirp(3.0, 0.5, 15.0, 0.02), seed=4,
                           position_std=POSITION_STD, velocity_std=VELOCITY_STD),
    }
    params = tmp_path / "robot.yaml"
    params.write_text("/**:\n  ros__parameters:\n    joint_names: [l_ankle, r_ankle, l_hip, "
                      "r_hip]\n    joint_groups: [2, 2]\n    joint_signs: [-1.0, -1.0, 1.0, "
                      "1.0]\n    joint_offsets: [0.0, 0.0, 0.1, 0.1]\n")
    path = tmp_path / "drives.mcap"
    write_mcap(path, recs, "/joint_position_command")
    payload = run_json(capsys, "identify", "--input", str(path), "--interface", "position",
                       "--params", str(params))
    assert [j["model_joint"] for j in payload["joints"]] == ["ankle", "ankle", "waist", "waist"]
    f = [j["bandwidth_hz"] for j in payload["joints"]]
    # 4 sigma over 30 seeds: 0.014 and 0.024 Hz for the ankles, 0.018 Hz a hip, 0.0013-0.0024
    # on zeta; propagated to the harmonic means (0.013 Hz) and the mean zeta (0.001).
    for got, want, tol in zip(f, (8.0, 10.0, 5.0, 5.0), (0.014, 0.024, 0.018, 0.018),
                              strict=True):
        assert got == pytest.approx(want, abs=tol)
    ankle, waist = payload["servo"]["bandwidth_hz"]
    assert ankle == pytest.approx(2.0 / (1.0 / f[0] + 1.0 / f[1]), rel=1e-12)
    assert ankle == pytest.approx(80.0 / 9.0, abs=0.013)
    assert waist == pytest.approx(5.0, abs=0.013)
    assert payload["servo"]["damping_ratio"] == pytest.approx(0.7, abs=0.001)
    assert any("the ankle drives differ by 2" in w for w in payload["warnings"])  # 22-23 %
    assert any("damping ratios spread" in w for w in payload["warnings"])


@pytest.fixture(scope="module")
def inputs(tmp_path_factory) -> dict[str, Path]:
    base = tmp_path_factory.mktemp("identify")
    ankle, waist = two_joint_recording()
    recs = {"ankle_pitch": ankle, "waist_pitch": waist}
    files = {"mcap": base / "ok.mcap", "csv": base / "ok.csv", "flat": base / "flat.csv",
             "garbage": base / "garbage.mcap", "nocolumn": base / "nocolumn.csv",
             "three": base / "three.csv", "noise": base / "noise.csv"}
    write_mcap(files["mcap"], recs, "/joint_position_command")
    write_csv(files["csv"], recs)
    flat = dr.record("position", 8.0, 0.55, np.full(1000, 0.1), position_std=POSITION_STD,
                     velocity_std=VELOCITY_STD)
    write_csv(files["flat"], {"ankle_pitch": flat, "waist_pitch": waist})
    files["garbage"].write_bytes(b"this is not an mcap file\n" * 10)
    files["binary"] = base / "binary.csv"
    files["binary"].write_bytes(bytes(range(256)) * 4)
    files["nocolumn"].write_text("t,ankle_pitch.position,ankle_pitch.command\n0,0,0\n")
    write_csv(files["three"], {"a": ankle, "b": waist, "c": waist})
    files["other"] = base / "other_robot.yaml"
    files["other"].write_text("/**:\n  ros__parameters:\n    joint_names: [hip, wrist]\n")
    return files


@pytest.mark.parametrize(("args", "needle"), [
    (["--input", "/nonexistent.mcap"], "--input '/nonexistent.mcap' does not exist"),
    (["--input", "{mcap}", "--command-topic", "/cmd"], "--command-topic '/cmd': no message"),
    (["--input", "{mcap}", "--joints", "ankle_pitch"], "--joints 'ankle_pitch': 1 joints"),
    (["--input", "{mcap}"], "--joints: not given, and /joint_states names 3 joints"),
    (["--input", "{mcap}", "--joints", "ankle_pitch,hip"], "hip not in /joint_states"),
    (["--input", "{mcap}", "--joints", "a,,b"], "--joints"),
    (["--input", "{garbage}"], "not a readable MCAP file"),
    (["--input", "{binary}"], "not a readable CSV text file"),
    (["--input", "{mcap}", "--command-topic", "/joint_states"],
     "--command-topic '/joint_states': sensor_msgs/msg/JointState in"),
    (["--input", "{csv}", "--command-topic", "/x"], "only for an MCAP input"),
    (["--input", "{nocolumn}"], "no column ankle_pitch.velocity"),
    (["--input", "{three}"], "--params: not given, and the command has 3 joints"),
    (["--input", "{flat}"], "joint 'ankle_pitch': flat setpoint"),
    (["--input", "{csv}", "--interface", "torque"], "invalid choice: 'torque'"),
    (["--input", "{csv}", "--params", "/nonexistent.yaml"], "does not exist"),
    (["--input", "{mcap}", "--params", "{other}"],
     "other_robot.yaml' joint_names 'hip,wrist': hip, wrist not in /joint_states"),
])
def test_bad_input_exits_2_with_one_line(inputs, capsys, args, needle):
    argv = [a.format(**inputs) for a in args]
    if "--interface" not in argv:
        argv += ["--interface", "position"]
    assert main(["identify", *argv, "--json"]) == 2
    out, err = capsys.readouterr()
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert needle in lines[0]


def test_a_refusal_in_a_real_process_is_one_line_and_no_traceback(inputs):
    """What a shell sees (test_cli.py's run_cli): exit status 2, one line, nothing on stdout."""
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    result = subprocess.run([sys.executable, "-m", "zmp_balance.analysis.cli", "identify",
                             "--input", str(inputs["flat"]), "--interface", "position"],
                            cwd=REPO, env=env, capture_output=True, text=True, timeout=120,
                            check=False)
    assert result.returncode == 2 and result.stdout == ""
    assert len(result.stderr.strip().splitlines()) == 1
    assert "flat setpoint" in result.stderr and "Traceback" not in result.stderr
