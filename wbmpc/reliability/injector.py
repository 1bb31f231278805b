"""Applies the faults of :mod:`wbmpc.reliability.faults` to a MuJoCo scene, once per control tick.

Sensor faults rewrite ``MjData.sensordata`` right after the physics step (every
reader of the next tick sees them); physical faults set ``xfrc_applied`` and the
table's ``dof_damping``/``dof_frictionloss``/load mass for the next step. SI units.
"""

from __future__ import annotations

import mujoco
import numpy as np

from wbmpc.reliability.faults import (
    SENSORS,
    BadCommand,
    Fault,
    FrictionChange,
    LoadChange,
    SensorBias,
    SensorDropout,
    SensorNoise,
    SolverFailure,
    TableJam,
    TorsoPush,
)

LOAD_SIDE = 0.4  # m: the load is a 0.4 x 0.4 x 0.2 m box (wbmpc.sim.table.add_table)


class FaultInjector:
    """Applies a scenario's faults to one ``Scene`` and ``MjData`` (see the module doc).

    :meth:`after_step` is called once per control tick after the physics step with
    the plan time the next tick starts at; it returns the lines to record (a fault
    starting or ending), each once.

    Attributes:
        sensor_slices: ``(sensor, "force" | "torque") -> slice`` of ``data.sensordata``
            for each F/T sensor of :data:`~wbmpc.reliability.faults.SENSORS`.
    """

    def __init__(self, faults, scene, data: mujoco.MjData):
        self.faults = tuple(faults)
        self.scene, self.data = scene, data
        m, obj = scene.model, mujoco.mjtObj
        self.sensor_slices = {}
        for name in SENSORS:
            for quantity in ("force", "torque"):
                i = scene.id(obj.mjOBJ_SENSOR, f"{name}_{quantity}")
                self.sensor_slices[name, quantity] = slice(
                    int(m.sensor_adr[i]), int(m.sensor_adr[i] + m.sensor_dim[i])
                )
        self._table = scene.id(obj.mjOBJ_BODY, "table")
        self._load = scene.id(obj.mjOBJ_BODY, "table_load")
        self._torso = scene.id(obj.mjOBJ_BODY, scene.robot.mujoco.push_body)  # model file
        dofs = [int(m.jnt_dofadr[scene.id(obj.mjOBJ_JOINT, f"table_{a}")]) for a in ("x", "y")]
        self._table_dofs = dofs
        self._damping0 = m.dof_damping[dofs].copy()
        self._rng = {
            id(f): np.random.default_rng(f.seed) for f in self.faults if isinstance(f, SensorNoise)
        }
        self._frozen: dict[int, np.ndarray] = {}  # a freeze's readings at its start
        self._corruption: dict[int, tuple[np.ndarray, np.ndarray]] = {}  # see _targets
        self._state: dict[int, bool] = {}  # fault -> was active
        # Plan times at which some fault starts or ends (``Fault.active``'s bounds): between
        # two of them the active set is fixed, so a tick only applies the active faults.
        edges = {f.start - 1e-9 for f in self.faults} | {f.end - 1e-9 for f in self.faults}
        self._edges = sorted(e for e in edges if np.isfinite(e))
        self._next_edge = 0  # index of the first edge not yet passed
        self._active: tuple[Fault, ...] = ()
        self._forces = False  # some fault set xfrc_applied on the last tick

    def replan_fails(self, t: float) -> bool:
        return any(isinstance(f, SolverFailure) and f.active(t) for f in self.faults)

    def bad_command(self, t: float) -> str | None:
        for f in self.faults:
            if isinstance(f, BadCommand) and f.active(t):
                return f.value
        return None

    def after_step(self, t: float) -> list[tuple[str, dict]]:
        """Apply every fault for the tick starting at plan time ``t``; the new lines.

        The active set is recomputed only when ``t`` passes a fault's start or end (and
        on the first call); a tick with no active fault costs one comparison."""
        lines: list[tuple[str, dict]] = []
        first = not self._state and self.faults
        if first or (self._next_edge < len(self._edges) and t >= self._edges[self._next_edge]):
            lines = self._switch(t)
        if not self._active and not self._forces:
            return lines
        d = self.data
        if self._forces:
            d.xfrc_applied[self._table] = 0.0
            d.xfrc_applied[self._torso] = 0.0
            self._forces = False
        for f in self._active:
            if isinstance(f, TableJam):
                if any(f.force):
                    d.xfrc_applied[self._table, :2] += f.force
                    self._forces = True
            elif isinstance(f, TorsoPush):
                d.xfrc_applied[self._torso, :2] += f.force * np.asarray(f.direction)
                self._forces = True
            elif isinstance(f, SensorNoise | SensorBias | SensorDropout):
                self._corrupt(f)
        return lines

    def _switch(self, t: float) -> list[tuple[str, dict]]:
        """The faults active at ``t``, each start or end said once; the jam damping set."""
        while self._next_edge < len(self._edges) and t >= self._edges[self._next_edge]:
            self._next_edge += 1
        lines = []
        for f in self.faults:
            on = f.active(t)
            if on != self._state.get(id(f), False):
                verb = "starts" if on else "ends"
                lines.append((f"fault {f.kind} {verb}: {f.describe()}", {"fault": f.kind}))
                if on:
                    self._switch_on(f)
            self._state[id(f)] = on
        self._active = tuple(f for f in self.faults if self._state[id(f)])
        jam = sum(f.damping for f in self._active if isinstance(f, TableJam))
        self.scene.model.dof_damping[self._table_dofs] = self._damping0 + jam  # c, plus a jam's
        return lines

    def _switch_on(self, f: Fault) -> None:
        m = self.scene.model
        if isinstance(f, LoadChange):
            m.body_mass[self._load] = f.mass
            s, h = LOAD_SIDE, 0.2
            m.body_inertia[self._load] = (
                f.mass / 12.0 * np.array([s * s + h * h, s * s + h * h, 2 * s * s])
            )
        elif isinstance(f, FrictionChange):
            self._damping0 = np.full(2, f.viscous)
            m.dof_damping[self._table_dofs] = f.viscous
            m.dof_frictionloss[self._table_dofs] = f.coulomb
        elif isinstance(f, SensorDropout) and f.mode == "freeze":
            self._frozen[id(f)] = self.data.sensordata[self._targets(f)[0]].copy()

    def _targets(self, f: Fault) -> tuple[np.ndarray, np.ndarray]:
        """``sensordata`` indices a sensor fault rewrites (sensor by sensor, force then
        torque) and, per index, its value: the noise's std, the bias (N or N m), else 0.
        Noise keeps only the entries with a std > 0, so one draw of ``size`` standard
        normals gives, in order, what a draw of 3 per sensor and quantity gave."""
        key = id(f)
        if key not in self._corruption:
            index, value = [], []
            for name in f.sensors:  # type: ignore[attr-defined]
                for quantity in ("force", "torque"):
                    s = self.sensor_slices[name, quantity]
                    force = quantity == "force"
                    if isinstance(f, SensorNoise):
                        v = np.full(3, f.force_std if force else f.torque_std)
                    elif isinstance(f, SensorBias):
                        v = np.asarray(f.force if force else f.torque, dtype=float)
                    else:
                        v = np.zeros(3)
                    if isinstance(f, SensorNoise) and v[0] <= 0.0:
                        continue
                    index.append(np.arange(s.start, s.stop))
                    value.append(v)
            empty = np.zeros(0)
            self._corruption[key] = (
                np.concatenate(index).astype(int) if index else empty.astype(int),
                np.concatenate(value) if value else empty,
            )
        return self._corruption[key]

    def _corrupt(self, f: Fault) -> None:
        sensed = self.data.sensordata
        index, value = self._targets(f)
        if not index.size:
            return
        if isinstance(f, SensorNoise):
            sensed[index] += self._rng[id(f)].standard_normal(index.size) * value
        elif isinstance(f, SensorBias):
            sensed[index] += value
        elif f.mode == "nan":  # type: ignore[attr-defined]
            sensed[index] = np.nan
        else:
            sensed[index] = self._frozen[id(f)]
