"""Command interfaces of a ros2_control robot: the acceleration command as velocity or position
setpoints (ROS-free).

The LQ servo commands u = [θ̈1, θ̈2] (eq. 7 assumes a feedback-linearised torque loop). A robot
that exposes velocity or position command interfaces (forward_command_controller,
joint_trajectory_controller) takes setpoints instead. :class:`SetpointIntegrator` turns u into
them, one control period dt at a time, per joint:

    a  = clip(u, ±a_max)                                    (non-finite u → 0, counted)
    w⁺ = w + dt a          − λ (w − θ̇_m)                   velocity setpoint
    r⁺ = r + dt w + dt²/2 a − λ (r − θ_m)                   position setpoint,   λ = dt/τ

(the exact integral of a held a over dt, plus a leak toward the measured joint θ_m, θ̇_m), then
limits: |w⁺| ≤ v_max; |r⁺ − r| ≤ dt v_max; r⁺ within the joint's position limits (a setpoint
held at a limit has its velocity setpoint zeroed outward, so w does not wind up); for the
velocity interface a w⁺ that would drive a joint at or past a position limit further out is
zeroed. Every clip is counted. ``command_interface``: ``acceleration`` passes a through,
``velocity`` sends w⁺, ``position`` sends r⁺.

Start and restart. :meth:`SetpointIntegrator.reinitialise` sets r = θ_m, w = θ̇_m (clamped into
the limits): the first setpoint then differs from the measured joint by dt θ̇_m + dt²/2 a only.
Call it when the loop starts, and when the robot was restarted under the controller (the
measured state jumped). A mode switch (safe → active, the supervisor's resume) does **not**
re-initialise: the integrator keeps integrating whatever acceleration the supervisor hands it
(the safe-mode rest command u = −d θ̇, then the blended LQ command), so the setpoint sequence
stays smooth. Its second difference is

    r_{k+1} − 2 r_k + r_{k−1} = dt² (u_k + u_{k−1})/2 − λ dt e^w_{k−1} − λ Δe^r_k,

with e^r = r − θ_m, e^w = w − θ̇_m, so across any switch |Δ²r| ≤ dt² a_max + λ (dt |e^w| +
|Δe^r|): the position setpoint never jumps, and its discrete acceleration is bounded by the
acceleration limit plus the leak's (small, λ = dt/τ) share. Re-initialising at the switch
instead would jump r by the servo's tracking error e^r, which a stiff position servo turns
into a torque spike of ω² e^r (the test shows both).

Servo lead (``servo_lead_hz``: the drive's bandwidth f per joint, ω = 2π f, ζ =
``servo_lead_damping``). The drive's closed loop G(s) = ω²/(s² + 2ζωs + ω²) (position) or
ω/(s + ω) (velocity) makes the joint lag the integrated setpoint. Sending its inverse applied
to the integrated trajectory,

    r_cmd = r⁺ + (2ζ/ω) w⁺ + a/ω²,          w_cmd = w⁺ + a/ω,

makes θ = G G⁻¹ θ_model = θ_model for a linear, unsaturated servo that matches its model: the
loop sees the ideal θ̈ = u again (minus the drive's interpolation delay). A servo with
ω ≠ ω̂ leaves θ/θ_model = (ω²/ω̂²)(s² + 2ζ̂ω̂s + ω̂²)/(s² + 2ζωs + ω²) (position), DC gain 1 and
bounded at all frequencies, so a wrong model costs accuracy, not stability of the inner
chain. The lead output obeys the same limits (position range, |Δr_cmd| ≤ v_max dt, |w_cmd| ≤
v_max, the velocity guard at a position limit). Across a mode switch it steps by
|Δa|/ω² ≤ 2 a_max/ω² (position): the servo's acceleration then steps by Δa, as an acceleration
interface would; the bumpless bound above holds for the integrated setpoint (lead off).

Drift. Without the leak (τ = ∞) the setpoint is the open-loop double integral of u: anything
the joint does that θ̈ = u does not predict (servo lag, a push, friction, a joint stopped at a
limit, a clipped command) stays in e^w and e^r for good: a constant unmodelled acceleration δ
grows e^w like δ t and e^r like δ t²/2. The LQ loop closes around the *measured* joint, so it
corrects the joint, not the setpoint offset; the servo then runs with a growing standing error.
With the leak, in continuous time (θ̈_m = u + δ):

    ė^w = −δ − e^w/τ,    ė^r = e^w − e^r/τ,

two stable first-order lags with time constant τ: |e^w| ≤ τ sup|δ| and |e^r| ≤ τ² sup|δ| from
rest (a constant δ settles at e^w = −τ δ, e^r = −τ² δ). The price: the leak also erodes the
standing error a position servo needs to move, e^r = 2ζ w/ω_n for a loop
θ̈ = ω_n²(r − θ) − 2ζ ω_n θ̇ tracking a ramp, by e^r/τ per second, i.e. a velocity shortfall
of 2ζ/(ω_n τ) of the commanded velocity (4.5 % for 5 Hz, ζ = 0.7, τ = 1 s; 0.45 % at 50 Hz).
τ ≫ 1/ω_n keeps the loop's dynamics and still bounds drift; the servo-aware design
(:mod:`zmp_balance.control.servo_design`) models the leak exactly. Without a measurement
(stale joint states, safe mode) pass ``measured=None``: no leak that period.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

__all__ = [
    "COMMAND_INTERFACES",
    "InterfaceLimits",
    "IntegratorCounters",
    "Setpoint",
    "SetpointIntegrator",
]

COMMAND_INTERFACES = ("acceleration", "velocity", "position")


@dataclass(frozen=True)
class InterfaceLimits:
    """Setpoint limits of a plane's two model joints: ``position`` [θ1_min, θ1_max, θ2_min,
    θ2_max] rad, ``velocity`` [|θ̇1|, |θ̇2|] rad/s, ``acceleration`` [|θ̈1|, |θ̈2|] rad/s²
    (the controller's limits; checked by the configuration)."""

    position: tuple[float, float, float, float]
    velocity: tuple[float, float]
    acceleration: tuple[float, float]

    def position_range(self, joint: int) -> tuple[float, float]:
        return self.position[2 * joint], self.position[2 * joint + 1]


@dataclass
class IntegratorCounters:
    """updates: calls of :meth:`SetpointIntegrator.update`; rejected: non-finite u entries
    replaced by 0; acceleration_clipped / velocity_clipped / position_clipped: entries a limit
    changed; bad_dt: a non-finite or negative dt (treated as 0: setpoint held);
    bad_measurement: a non-finite measurement (no leak that period); reinitialised."""

    updates: int = 0
    rejected: int = 0
    acceleration_clipped: int = 0
    velocity_clipped: int = 0
    position_clipped: int = 0
    bad_dt: int = 0
    bad_measurement: int = 0
    reinitialised: int = 0


@dataclass(frozen=True, slots=True)
class Setpoint:
    """What goes to the robot: ``values`` [joint1, joint2] in the interface's unit (rad/s² |
    rad/s | rad), always finite and within the limits; ``clipped``: a limit acted."""

    interface: str
    values: tuple[float, float]
    clipped: bool


def _clip(value: float, low: float, high: float) -> float:
    return low if value < low else (high if value > high else value)


@dataclass
class SetpointIntegrator:
    """Acceleration command → velocity / position setpoints (see the module docstring).

    ``leak_time_constant`` τ [s]: pull of the setpoint toward the measured joint; ``math.inf``
    for a pure integration. State: ``position`` r and ``velocity`` w per joint (kept for every
    interface; the position one is the estimate the velocity interface's limit guard uses).
    """

    interface: str
    limits: InterfaceLimits
    leak_time_constant: float
    servo_lead_hz: tuple[float, float] | None = None
    servo_lead_damping: float = 0.7
    position: list[float] = field(default_factory=lambda: [0.0, 0.0])
    velocity: list[float] = field(default_factory=lambda: [0.0, 0.0])
    initialised: bool = False
    counters: IntegratorCounters = field(default_factory=IntegratorCounters)

    def __post_init__(self) -> None:
        if self.interface not in COMMAND_INTERFACES:
            raise ValueError(f"interface = {self.interface!r}: must be one of "
                             f"{', '.join(COMMAND_INTERFACES)}")
        tau = float(self.leak_time_constant)
        if not (tau > 0.0):  # also refuses NaN; inf is allowed (no leak)
            raise ValueError(f"leak_time_constant = {tau!r}: must be > 0 s (inf: no leak)")
        self.leak_time_constant = tau
        self._lead = None
        if self.servo_lead_hz is not None:
            f1, f2 = (float(x) for x in self.servo_lead_hz)
            zeta = float(self.servo_lead_damping)
            if not (all(math.isfinite(f) and f > 0.0 for f in (f1, f2))
                    and math.isfinite(zeta) and zeta > 0.0):
                raise ValueError(f"servo lead {self.servo_lead_hz!r} Hz, damping {zeta!r}: "
                                 f"every bandwidth and the damping ratio must be > 0")
            omegas = (2.0 * math.pi * f1, 2.0 * math.pi * f2)
            if self.interface == "position":  # r_cmd = r + (2ζ/ω) w + a/ω²
                self._lead = tuple((2.0 * zeta / w, 1.0 / (w * w)) for w in omegas)
            elif self.interface == "velocity":  # w_cmd = w + a/ω
                self._lead = tuple((0.0, 1.0 / w) for w in omegas)
        self._sent = [math.nan, math.nan]

    # -- (re)start -----------------------------------------------------------------------

    def reinitialise(self, theta1: float, theta2: float, dtheta1: float, dtheta2: float
                     ) -> bool:
        """Start from the measured state (clamped into the limits); False, and nothing
        changed, if a value is not finite."""
        values = (theta1, theta2, dtheta1, dtheta2)
        if not all(math.isfinite(x) for x in values):
            self.counters.bad_measurement += 1
            return False
        for j in range(2):
            low, high = self.limits.position_range(j)
            vmax = self.limits.velocity[j]
            self.position[j] = _clip(float(values[j]), low, high)
            self.velocity[j] = _clip(float(values[2 + j]), -vmax, vmax)
        self.initialised = True
        self._sent = list(self.position if self.interface == "position" else self.velocity)
        self.counters.reinitialised += 1
        return True

    # -- one control period --------------------------------------------------------------

    def update(self, u1: float, u2: float, dt: float,
               measured: Sequence[float] | None = None) -> Setpoint:
        """Integrate [θ̈1, θ̈2] over ``dt`` [s] and return the setpoint for this period.

        ``measured``: [θ1, θ2, θ̇1, θ̇2] for the leak (None: no leak). Before the first
        :meth:`reinitialise`, a finite ``measured`` initialises the integrator; without one a
        RuntimeError is raised (a setpoint must never come from nowhere).
        """
        counters = self.counters
        meas: tuple[float, ...] | None = None
        if measured is not None:
            meas = tuple(float(x) for x in measured)
            if len(meas) != 4 or not all(math.isfinite(x) for x in meas):
                counters.bad_measurement += 1
                meas = None
        if not self.initialised:
            if meas is None:
                raise RuntimeError("SetpointIntegrator.update before reinitialise: no state "
                                   "to integrate from")
            self.reinitialise(*meas)
        counters.updates += 1
        dt = float(dt)
        if not (math.isfinite(dt) and dt >= 0.0):
            counters.bad_dt += 1
            dt = 0.0
        tau = self.leak_time_constant
        lam = 0.0 if meas is None else min(1.0, dt / tau)
        lim = self.limits
        clipped = False
        out = [0.0, 0.0]
        for j, u in enumerate((u1, u2)):
            u = float(u)
            if not math.isfinite(u):
                counters.rejected += 1
                u = 0.0
                clipped = True
            amax = lim.acceleration[j]
            a = _clip(u, -amax, amax)
            if a != u:
                counters.acceleration_clipped += 1
                clipped = True
            r, w = self.position[j], self.velocity[j]
            w_new = w + dt * a
            r_new = r + dt * w + 0.5 * dt * dt * a
            if lam:
                w_new -= lam * (w - meas[2 + j])
                r_new -= lam * (r - meas[j])
            vmax = lim.velocity[j]
            low, high = lim.position_range(j)
            if not -vmax <= w_new <= vmax:
                w_new = _clip(w_new, -vmax, vmax)
                counters.velocity_clipped += 1
                clipped = clipped or self.interface != "acceleration"
            step = r_new - r
            if not -vmax * dt <= step <= vmax * dt:
                r_new = r + _clip(step, -vmax * dt, vmax * dt)
                counters.velocity_clipped += 1
                clipped = clipped or self.interface == "position"
            if not low <= r_new <= high:
                r_new = _clip(r_new, low, high)
                counters.position_clipped += 1
                clipped = clipped or self.interface == "position"
            if (r_new >= high and w_new > 0.0) or (r_new <= low and w_new < 0.0):
                w_new = 0.0  # held at a limit: no velocity setpoint winding up outward
                clipped = clipped or self.interface == "velocity"
            if self.interface == "velocity":
                joint = r_new if meas is None else meas[j]
                if (joint >= high and w_new > 0.0) or (joint <= low and w_new < 0.0):
                    w_new = 0.0
                    counters.position_clipped += 1
                    clipped = True
            # Last line of defence: the state stays finite and inside the limits whatever came in.
            if not math.isfinite(w_new):
                w_new = 0.0
            if not math.isfinite(r_new):
                r_new = _clip(r, low, high)
            self.position[j], self.velocity[j] = r_new, w_new
            if self.interface == "acceleration":
                out[j] = a
                continue
            value = r_new if self.interface == "position" else w_new
            if self._lead is not None:
                value, lead_clipped = self._with_lead(j, value, w_new, a, dt, meas)
                clipped = clipped or lead_clipped
            out[j] = value
            self._sent[j] = value
        return Setpoint(self.interface, (out[0], out[1]), clipped)

    def _with_lead(self, j: int, value: float, w: float, a: float, dt: float,
                   meas: tuple[float, ...] | None) -> tuple[float, bool]:
        """The servo inverse on top of the integrated setpoint, then the same limits."""
        c1, c2 = self._lead[j]
        lead = value + c1 * w + c2 * a
        if not math.isfinite(lead):
            return value, True
        vmax = self.limits.velocity[j]
        low, high = self.limits.position_range(j)
        before = lead
        if self.interface == "position":
            prev = self._sent[j] if math.isfinite(self._sent[j]) else value
            lead = _clip(lead, prev - vmax * dt, prev + vmax * dt)
            lead = _clip(lead, low, high)
        else:
            lead = _clip(lead, -vmax, vmax)
            joint = self.position[j] if meas is None else meas[j]
            if (joint >= high and lead > 0.0) or (joint <= low and lead < 0.0):
                lead = 0.0
        if lead != before:
            self.counters.velocity_clipped += 1
        return lead, lead != before
