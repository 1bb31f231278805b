"""A jammed table (Eq. 9's soft termination) and stale sensors: stop, then release.

:class:`JamDetector`, run every ``CHECK_TICKS`` ticks (10 ms) while both hands hold the
table, over the last ``JAM_WINDOW`` s: with the plan's table displacement ``P`` (world,
the plan's velocity turned by the feet drift), the measured one ``M``, ``u = P/|P|``, and
the hands' mean horizontal force on the table along ``u``, ``F`` (``sum_s (R_s F_s)_xy``,
the wrist readings turned to the world), the table is blocked when all of

* it was planned to travel (``|P| >= JAM_MIN_TRAVEL``) and moved less than
  ``JAM_SPEED_RATIO`` of it (``M . u < 0.3 |P|``);
* the hands push along it: ``F >= JAM_PUSH_SHARE * force_limit``;
* something else resists: the table's own dynamics (mass ``m``, casters ``c``, ``b`` as
  configured) explain less than ``F`` by ``JAM_OBSTACLE_SHARE * force_limit``:
  ``F - (c max(v . u, 0) + b) - m a . u >= 20 N``, with ``v`` its mean velocity and
  ``a`` its acceleration over the window (Coulomb counted in full: a table at rest may
  hold up to ``b``);
* and it does not yield (issue 25: a table that got harder to push is no jam): for
  ``JAM_DWELL`` s in a row the hands' force over the last ``JAM_RECENT`` s was at least
  ``JAM_YIELD_SHARE`` of the largest push the balance allows (``max_push``, N: the online
  force model and the hands' Eq. 9 push up to it when the table lags) while the table's
  speed over those ``JAM_RECENT`` s stayed under ``JAM_YIELD_RATIO`` of the plan's; or
  the table moves against the push (``v . u <= -JAM_BACK_SPEED``: something pushes it
  back).

A free push keeps ``M . u`` near ``|P|`` (0.9-1.1 after its first step); a table that
hits an obstacle drops to a tenth of it within 0.1 s while the hands push 40-100 N. A
table whose casters reach a carpet (friction x4) drops as fast, to rest: its Coulomb
friction (80 N) holds it until the hands push harder, and at 90-100 N it moves again;
only the force it is pushed with tells the two apart. Measured (the fault matrix's
``table_jam``, 5000 N s/m, and ``step_friction_x4_push``): once the push passes 96 N the
jammed table creeps at 15-17 % of the plan's speed, flat, while the carpeted one goes
from 15 % to 40 % within 60 ms. The third test tells a jam from
a table that lags the plan because it is being turned round (a 55 kg table from a
push into a pull lags ~1 s, the hands pulling 31 N, of which its friction and inertia
take all but ~4 N). The earlier test stays as a backstop for a table that creeps: the
net horizontal force above ``max_push`` for ``JAM_TIME`` s while the table moved less
than ``JAM_SPEED_RATIO`` of its plan.

**A stall is no jam** (issue 25, friction x6: a Coulomb ``b`` = 120 N, the largest push
itself). Such a table does not yield at the largest push either, and creeps there just as
the fault matrix's jam does (1.6-2 cm/s at 110-135 N, measured): what tells the two apart
is how the table stopped. Over the last ``DROP_HISTORY`` s of checks, the table's
resistance ``R_k = F_k - m a_k`` (``a_k`` its acceleration along ``u`` since the check
before) is fitted as ``R = c v + b`` on the latest run of checks that slowed it by at
least ``DROP_DECEL`` at a speed within ``DROP_BAND`` of the plan's
(:func:`drop_resistance`). A friction step stops the table at a constant rate: ``R`` is
flat, ``c`` small (measured in the loop: x6 push c 181 N s/m, b 117 N over 7 checks; x6
pull 110 N s/m, 123 N over 7); an obstacle that gives stops it in a few checks with
``R`` rising steeply with the speed (the jam: 3933 N s/m, b 34 N, over 5 checks). A table
that does not yield at the largest push and whose drop fits
``c < WALL_VISCOUS`` with ``b >= STALL_SHARE max_push`` is a **stall**: it needs more than
the balance allows, and the robot stops and holds it. Anything else (no drop long enough
to fit, a steep or a weak resistance, a table pushed back, the force backstop) is a jam.

:class:`Supervisor`: on a jam the commands become a stop for ``STOP_CYCLES`` cycles, then
HANDS with zero axes: the mode machine defers the switch until the robot is at rest,
and HANDS opens the grippers (release); the operator's commands are ignored for the
rest of the run. On a stall (an event with ``detector`` "stall") the command that pushed
into it becomes a stop for as long as the operator keeps asking for it (the same mode,
axes the same way: a positive dot product with its axes): the robot comes to rest still
holding the table (outcome "stop"); any other command (another mode, the stick let go,
turned or reversed) resumes, the window test starting afresh. While a sensor is stale the
commands are a stop. SI units.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import replace

import numpy as np

from wbmpc.core.events import Event, Kind
from wbmpc.object_layer.commands import Mode, TeleopCommand
from wbmpc.sim import guard_kernels as gk
from wbmpc.sim.guard_kernels import J_COUNT, J_HELD, J_KEPT, J_NEXT, window_add

JAM_TIME = 0.5  # s of the hands' net horizontal force above the limit that make a jam
JAM_WINDOW = 0.25  # s of the table's planned and measured travel compared
JAM_MIN_TRAVEL = 0.01  # m: planned travel over the window below which nothing is said
JAM_SPEED_RATIO = 0.3  # the table moved less than this share of its planned travel
JAM_PUSH_SHARE = 0.3  # and the hands pushed along it with this share of the force limit
JAM_OBSTACLE_SHARE = 0.2  # of which this share of the limit is more than the table takes
JAM_YIELD_SHARE = 0.8  # of the largest push the balance allows, reached without yielding
JAM_RECENT = 0.1  # s: the hands' force that must reach it, averaged over this
JAM_BACK_SPEED = 0.01  # m/s: the table moving against the push this fast is pushed back
JAM_DWELL = 0.08  # s the table must not yield at that push (its speed over JAM_RECENT)
JAM_YIELD_RATIO = 0.2  # "does not yield": under this share of the plan's speed meanwhile
STOP_CYCLES = 2  # cycles of stop before the release is asked
DROP_HISTORY = 0.5  # s of the table's measured speed and push kept for the drop's fit
DROP_DECEL = 0.3  # m/s^2: a check slowing the table at least this fast is in its drop
DROP_BAND = (0.1, 0.95)  # of the plan's speed: the drop's speeds that are fitted
DROP_SAMPLES = 4  # checks in the drop, at least, for a fit
DROP_SPREAD = 0.2  # of the plan's speed: the fitted speeds span at least this
WALL_VISCOUS = 1000.0  # N s/m: a resistance rising faster with speed is an obstacle
STALL_SHARE = 0.6  # of the largest push: a stall's Coulomb (the fit's b) is at least this


def drop_resistance(speed: np.ndarray, push: np.ndarray, mass: float, period: float,
                    plan_speed: float) -> tuple[int, float, float] | None:  # fmt: skip
    """``(n, c, b)``: the table's resistance ``R = F - m a`` against its speed over the drop
    that stopped it, fitted as ``R = c v + b`` (N s/m, N) on its ``n`` checks; None
    without enough of a drop (module doc).

    ``speed`` and ``push`` (N) are the table's measured speed and the hands' push along the
    plan, one per check ``period`` s apart, oldest first; ``a_k = (v_k - v_{k-1}) / period``
    at the speed ``(v_k + v_{k-1}) / 2`` between the two, pushed with ``F_k``.
    The checks fitted are the latest run of checks in a row that slow the table at least
    ``DROP_DECEL`` at a speed within ``DROP_BAND`` of ``plan_speed`` (m/s), of at least
    ``DROP_SAMPLES`` checks spanning ``DROP_SPREAD`` of the plan's speed (a table that
    stops in one check, or a table that never moved, give no fit). Shorter runs after it
    are passed over: a table creeping at the limit after its drop jitters by 0.5-1 cm/s
    in single checks (friction x6 at Δt = 50 ms: at 1 % of the plan's speed, inside the
    band), and taken as the latest run they hid the drop, 0.3 s before.
    """
    v = np.asarray(speed, dtype=float)
    accel = np.diff(v) / period
    v, force = (v[1:] + v[:-1]) / 2.0, np.asarray(push, dtype=float)[1:]
    low, high = DROP_BAND
    slowing = (accel <= -DROP_DECEL) & (v >= low * plan_speed) & (v <= high * plan_speed)
    sel = None
    end = slowing.size - 1
    while end >= 0:  # the latest run of such checks that can be fitted: the drop
        if not slowing[end]:
            end -= 1
            continue
        start = end
        while start > 0 and slowing[start - 1]:
            start -= 1
        run = slice(start, end + 1)
        if end + 1 - start >= DROP_SAMPLES and np.ptp(v[run]) >= DROP_SPREAD * plan_speed:
            sel = run
            break
        end = start - 1  # too short or too narrow (a creeping table's jitter): further back
    if sel is None:
        return None
    resistance = force[sel] - mass * accel[sel]
    c, b = np.polyfit(v[sel], resistance, 1)
    return end + 1 - start, float(c), float(b)


class JamDetector:
    """The window test of the module doc; :meth:`sample` every check, :meth:`reset` when
    the hands let go. The window's samples live in a ring buffer with running sums.
    ``table``: (mass kg, c N s/m, b N) of the table as configured; ``max_push`` (N): the
    largest push the balance allows (default ``force_limit``)."""

    def __init__(self, checks: int, period: float, force_limit: float,
                 table: tuple[float, float, float], max_push: float | None = None):  # fmt: skip
        self.period, self.force_limit, self.checks = period, force_limit, checks
        self.max_push = force_limit if max_push is None else max_push
        self.recent = max(round(JAM_RECENT / period), 1)
        self.mass, self.viscous, self.coulomb = table
        self._buffer = np.zeros((checks, 6))  # v_plan (2), v_meas (2), force (2) per check
        self._history = np.zeros((max(round(DROP_HISTORY / period), checks), 4))  # v_meas, F
        # the next row, the rows in the window, the checks in the history (its newest row
        # is kept - 1 modulo its size), the checks held at the largest push: an array, as
        # the sums and ``last``, for the runs' compiled checks (wbmpc.sim.guard_kernels)
        self._at = np.zeros(4, dtype=np.int64)
        self._last = np.zeros(4)
        self.kind = ""  # the latest True of sample: "jam", "pushed back" or "stall" (module doc)
        self.drop: tuple[int, float, float] | None = None  # its drop's fit, (n, c N s/m, b N)
        self._sums = np.zeros(6)
        self.recent_push = 0.0  # N along the plan over the last JAM_RECENT s (when tested)

    @property
    def last(self) -> tuple[float, float, float, float]:
        """The last window test's planned travel (m), share moved, push and obstacle (N)."""
        return tuple(self._last.tolist())

    @property
    def _next(self) -> int:
        return int(self._at[J_NEXT])

    @property
    def _count(self) -> int:
        return int(self._at[J_COUNT])

    @property
    def _kept(self) -> int:
        return int(self._at[J_KEPT])

    def reset(self) -> None:
        self._sums[:] = 0.0
        self._at[:] = 0
        self._last[:] = 0.0

    def at_rest(self) -> bool:
        """In :meth:`reset`'s state (a check without a grasp changes nothing then)."""
        return not (self._at.any() or self._sums.any() or self._last.any())

    def arrays(self) -> tuple[np.ndarray, ...]:
        """The window's state, changed in place by the runs' compiled checks: the ring
        (checks x 6), the history (rows x 4), the sums (6), the counters (4, int64, the
        ``J_*`` of :mod:`wbmpc.sim.guard_kernels`) and ``last`` (4)."""
        return self._buffer, self._history, self._sums, self._at, self._last

    def sample(self, planned: np.ndarray, measured: np.ndarray, force: np.ndarray) -> bool:
        """Add one check's velocities (m/s) and force (N, on the table); True: jammed."""
        at = self._at
        window_add(self._buffer, self._history, self._sums, at[J_NEXT], at[J_COUNT],
                   at[J_KEPT], planned, measured, force)  # fmt: skip
        at[J_KEPT] += 1
        at[J_NEXT] = (at[J_NEXT] + 1) % self.checks
        at[J_COUNT] = min(at[J_COUNT] + 1, self.checks)
        if self._count < self.checks:
            return False
        px, py, mx, my, fx, fy = self._sums.tolist()
        speed = math.sqrt(px * px + py * py)  # as the compiled checks compute it
        travel = speed * self.period
        if travel < JAM_MIN_TRAVEL:
            return False
        ux, uy = px / speed, py / speed
        along = mx * ux + my * uy  # the measured velocities' sum along the plan's
        moved = along / speed
        push = (fx * ux + fy * uy) / self.checks
        first, last = (
            self._buffer[self._next, 2:4].tolist(),
            self._buffer[self._next - 1, 2:4].tolist(),
        )
        accel = ((last[0] - first[0]) * ux + (last[1] - first[1]) * uy) / (
            (self.checks - 1) * self.period
        )
        mean = along / self.checks
        obstacle = push - (self.viscous * max(mean, 0.0) + self.coulomb) - self.mass * accel
        self._last[:] = (travel, moved, push, obstacle)
        if not (
            moved < JAM_SPEED_RATIO
            and push >= JAM_PUSH_SHARE * self.force_limit
            and obstacle >= JAM_OBSTACLE_SHARE * self.force_limit
        ):
            return False
        rows = self._buffer[(self._next - 1 - np.arange(self.recent)) % self.checks]
        planned_speed = float(np.mean(rows[:, 0] * ux + rows[:, 1] * uy))
        recent = float(np.mean(rows[:, 4] * ux + rows[:, 5] * uy))  # the latest push along u
        yielded = float(np.mean(rows[:, 2] * ux + rows[:, 3] * uy)) / max(planned_speed, 1e-9)
        self.recent_push = recent
        if mean <= -JAM_BACK_SPEED:  # pushed back: nothing to wait for
            self.kind, self.drop = "pushed back", None
            return True
        held = recent >= JAM_YIELD_SHARE * self.max_push and yielded < JAM_YIELD_RATIO
        at[J_HELD] = at[J_HELD] + 1 if held else 0
        if int(at[J_HELD]) * self.period < JAM_DWELL - 1e-9:
            return False
        self.drop = self._drop(ux, uy, planned_speed)
        stall = self.drop is not None and self.drop[1] < WALL_VISCOUS
        stall = stall and self.drop[2] >= STALL_SHARE * self.max_push
        self.kind = "stall" if stall else "jam"
        return True

    def _drop(self, ux: float, uy: float, plan_speed: float) -> tuple[int, float, float] | None:
        """:func:`drop_resistance` over the history, along ``u``."""
        size = self._history.shape[0]
        n = min(self._kept, size)
        rows = self._history[(self._kept - n + np.arange(n)) % size]
        speed = rows[:, 0] * ux + rows[:, 1] * uy
        push = rows[:, 2] * ux + rows[:, 3] * uy
        return drop_resistance(speed, push, self.mass, self.period, plan_speed)


class Supervisor:
    """Stops and releases on a jam; stops while a sensor is stale (see module doc).

    :meth:`check` gets, every check, the plan's table velocity, the measured one and the
    hands' horizontal force on the table (world), and whether the wrist readings are
    trusted (a held force says nothing about the table: no jam test then).

    Args:
        events: the run's event list (appended to).
        check_period: s between checks.
        table: (mass kg, c N s/m, b N) of the table as configured.
        force_limit: N, the hands' Eq. 9 force limit (the executor's impedance).
        grasped: whether both hands hold the table now.
        max_push: N, the largest push the balance allows (default ``force_limit``).
    """

    def __init__(self, events: list, check_period: float, table: tuple[float, float, float],
                 *, force_limit: float, grasped: Callable[[], bool],
                 max_push: float | None = None):  # fmt: skip
        self.events, self.grasped = events, grasped
        self.limit = force_limit
        self.max_push = force_limit if max_push is None else max_push
        checks = round(JAM_WINDOW / check_period)
        self.jam = JamDetector(checks, check_period, self.limit, table, self.max_push)
        self.over_since: float | None = None
        self.jammed_at: float | None = None
        self.cycles_since_jam = 0
        self.stale = False
        self.stopped = False
        self.released = False
        self.holding = False  # a stall: the operator's command that pushed into it is a stop
        self.held_command: tuple | None = None  # (mode, axes) of that command
        self.stalls = 0

    def quiet_ready(self) -> bool:
        """The runs' compiled checks may stand in for :meth:`check`: no jam, no stall
        held, no force backstop counting, and without a grasp the window at rest."""
        return (self.jammed_at is None and self.over_since is None and not self.holding
                and (self.grasped() or self.jam.at_rest()))  # fmt: skip

    def fill_layout(self, par: np.ndarray) -> None:
        """The jam window's constants into ``par`` (``P_*`` of
        :mod:`wbmpc.sim.guard_kernels`), for the compiled checks."""
        jam = self.jam
        par[gk.P_JAM_PERIOD], par[gk.P_MIN_TRAVEL] = jam.period, JAM_MIN_TRAVEL
        par[gk.P_SPEED_RATIO] = JAM_SPEED_RATIO
        par[gk.P_PUSH_LIMIT] = JAM_PUSH_SHARE * jam.force_limit
        par[gk.P_OBSTACLE_LIMIT] = JAM_OBSTACLE_SHARE * jam.force_limit
        par[gk.P_VISCOUS], par[gk.P_COULOMB], par[gk.P_TABLE_MASS] = (
            jam.viscous, jam.coulomb, jam.mass)  # fmt: skip
        par[gk.P_MAX_PUSH] = self.max_push

    def stale_changed(self, t: float, stale: bool) -> None:
        if stale:
            message = "a sensor is stale: commanding a stop"
            self.events.append(
                Event(t=t, kind=Kind.SAFETY, message=message, data={"detector": "stale"})
            )
            self.stopped = True
        else:
            self.events.append(
                Event(t=t, kind=Kind.SAFETY, message="sensors good again: commands resume")
            )
        self.stale = stale

    def check(self, t: float, planned: np.ndarray | None, measured: np.ndarray,
              force: np.ndarray, *, trusted: bool = True) -> None:  # fmt: skip
        """One check at plan time ``t``: ``planned`` the plan's table velocity now (world,
        m/s; None without a grasp in the plan), ``measured`` the table's, ``force`` (N,
        (2,)) the hands' net horizontal force on it; ``trusted``: no wrist reading held."""
        if self.jammed_at is not None:
            if not self.released and not self.grasped():
                self.released = True
                self.events.append(
                    Event(t=t, kind=Kind.SAFETY, message="released the table after the jam")
                )
            return
        if not trusted or not self.grasped():
            self.over_since = None
            self.jam.reset()
            return
        sampled = planned is not None and not self.holding  # holding: stopping at rest
        if sampled and self.jam.sample(planned, measured, force):
            travel, moved, push, obstacle = self.jam.last
            if self.jam.kind == "stall":
                self._stalled(t, float(np.hypot(*force)))
                return
            why = (
                f"jam: the table moved {moved:.0%} of its planned {travel * 1e3:.0f} mm in "
                f"{JAM_WINDOW:g} s while the hands pushed {push:.0f} N, {obstacle:.0f} N more "
                f"than it takes; it does not yield at {self.jam.recent_push:.0f} N (the most "
                f"the balance allows: {self.max_push:.0f} N){self._drop_said()}"
            )
            self._jammed(t, why, float(np.hypot(*force)))
            return
        fx, fy = float(force[0]), float(force[1])
        net = math.sqrt(fx * fx + fy * fy)  # as the compiled checks compute it
        travel, moved = self.jam.last[:2]
        following = planned is not None and travel >= JAM_MIN_TRAVEL and moved >= JAM_SPEED_RATIO
        if net <= self.max_push or following:  # pushing hard on a table that follows: no jam
            self.over_since = None
        elif self.over_since is None:
            self.over_since = t
        elif t - self.over_since >= JAM_TIME - 1e-9:
            self._jammed(t, f"jam: the hands' net force above {self.max_push:.0f} N for "
                            f"{JAM_TIME:g} s ({net:.0f} N now)", net)  # fmt: skip

    def _drop_said(self) -> str:
        """What the drop's fit says of a jam (module doc), for its event."""
        if self.jam.kind == "pushed back":
            return ", and it moves against the push"
        if self.jam.drop is None:
            return ", and no drop as it stopped tells friction from an obstacle"
        n, c, b = self.jam.drop
        return f"; as it stopped, it held back c v + b, c {c:.0f} N s/m, b {b:.0f} N ({n} checks)"

    def _stalled(self, t: float, force: float) -> None:
        n, c, b = self.jam.drop  # type: ignore[misc]
        message = (
            f"the table needs more than the balance allows: it does not yield at "
            f"{self.jam.recent_push:.0f} N (the most: {self.max_push:.0f} N) and held it back "
            f"with {b:.0f} N whatever its speed as it stopped ({c:.0f} N s/m over {n} checks: "
            f"friction, not an obstacle): stopping, holding it"
        )
        data = {"force": force, "detector": "stall", "coulomb": b, "viscous": c}
        self.events.append(Event(t=t, kind=Kind.SAFETY, message=message, data=data))
        self.stopped, self.holding, self.held_command = True, True, None
        self.stalls += 1

    def _jammed(self, t: float, why: str, force: float) -> None:
        self.jammed_at, self.stopped = t, True
        message, data = f"{why}: stopping, then releasing", {"force": force, "detector": "jam"}
        self.events.append(Event(t=t, kind=Kind.SAFETY, message=message, data=data))

    def filter(self, now: float, command: TeleopCommand | None, mode: Mode | None):
        if self.jammed_at is not None:
            self.cycles_since_jam += 1
            if self.cycles_since_jam <= STOP_CYCLES:
                walking = mode if mode is not None and mode.walks else Mode.OBJECT
                return TeleopCommand(
                    time=now, mode=walking, axes=(0.0, 0.0, 0.0), buttons=frozenset({"stop"})
                )
            return TeleopCommand(time=now, mode=Mode.HANDS, axes=(0.0, 0.0, 0.0))
        if self.holding and command is not None:
            if self.held_command is None:  # the command that pushed into the stall
                self.held_command = (command.mode, command.axes)
            mode, axes = self.held_command
            same_way = float(np.dot(axes, command.axes)) > 0.0  # a live stick's noise too
            if command.mode is mode and same_way:
                return replace(command, axes=(0.0, 0.0, 0.0), buttons=command.buttons | {"stop"})
            self.holding, self.held_command = False, None  # the operator asks something else
            self.jam.reset()
            message = "the operator asks for another motion: commands resume after the stall"
            self.events.append(Event(t=now, kind=Kind.SAFETY, message=message))
        if self.stale and command is not None:
            return replace(command, axes=(0.0, 0.0, 0.0), buttons=command.buttons | {"stop"})
        return command
