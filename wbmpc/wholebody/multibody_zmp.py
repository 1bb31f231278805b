"""ZMP of a whole-body joint trajectory (Pinocchio centroidal dynamics), Sec. VII.

The torso layer plans with a point mass ``m`` at the CoM ``c`` held at height
``z_r``. The real robot's ZMP also depends on the rate of its angular
momentum about the CoM ``L̇`` and on vertical CoM accelerations. With ``f``
the hand force ON the robot applied at ``p_h``, the feet must supply

    f_feet   = m (c̈ + g e_z) - f
    τ_feet,O = c × m (c̈ + g e_z) + L̇ - p_h × f         (moments about the origin)

and the ZMP on the floor (z = 0) is ``p_x = -τ_y / f_z``, ``p_y = τ_x / f_z``.
For a point mass at constant height this reduces to the torso layer's
``zmp = c - c_z c̈ / g + z_h f / (m g)`` (force on the robot, ``z_h`` its
height), which :func:`point_mass_zmp` evaluates.

The torso layer closes the loop (end of Sec. VII) by shifting its ZMP
reference by the error: ``zmp_d' = zmp_d - (zmp_multibody - zmp_point_mass)``
and re-solving.

Velocities and accelerations come from central differences of the samples
on the configuration manifold (one-sided at the ends), so the result is as
smooth as the trajectory's period allows; use the same differences for the
point-mass side (:func:`finite_difference_acceleration`) to compare like with like.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from wbmpc.core.errors import InvalidProblemError
from wbmpc.core.geometry import FloatArray
from wbmpc.core.robot import RobotModel
from wbmpc.wholebody.trajectory import JointTrajectory


@dataclass(frozen=True, kw_only=True)
class ZmpTrace:
    """Whole-body ZMP along a trajectory (all arrays have one row per sample).

    Attributes:
        times: (n,) s.
        zmp: (n, 2) m, on the floor.
        com: (n, 3) m; com_acceleration (n, 3) m/s^2.
        angular_momentum_rate: (n, 3) N m, about the CoM, world axes.
    """

    times: FloatArray
    zmp: FloatArray
    com: FloatArray
    com_acceleration: FloatArray
    angular_momentum_rate: FloatArray


_DATA: dict[int, tuple[pin.Model, pin.Data]] = {}


def _data(robot: RobotModel) -> pin.Data:
    """A workspace per model, reused (creating one costs about a millisecond)."""
    entry = _DATA.get(id(robot.model))
    if entry is None or entry[0] is not robot.model:
        entry = (robot.model, robot.new_data())
        _DATA[id(robot.model)] = entry
    return entry[1]


def _mass_gravity(model: pin.Model) -> tuple[float, float]:
    """Total mass (kg) and |g| (m/s^2) of ``model``, read once per model (each of its
    inertias is a fresh Python object on every access)."""
    entry = _CONSTANTS.get(id(model))
    if entry is None or entry[0] is not model:
        mass = float(sum(inertia.mass for inertia in model.inertias))
        entry = (model, mass, float(np.linalg.norm(model.gravity.linear)))
        _CONSTANTS[id(model)] = entry
    return entry[1], entry[2]


_CONSTANTS: dict[int, tuple[pin.Model, float, float]] = {}


def finite_difference_acceleration(values: FloatArray, times: FloatArray) -> FloatArray:
    """Second differences of rows at ``times`` (n,), ends copied:
    ``2 ((x_{k+1} - x_k) / h_k - (x_k - x_{k-1}) / h_{k-1}) / (h_{k-1} + h_k)``, which is
    ``(x_{k+1} - 2 x_k + x_{k-1}) / T^2`` on a uniform grid."""
    values = np.asarray(values, dtype=float)
    out = np.zeros_like(values)
    if values.shape[0] >= 3:
        h = np.diff(np.asarray(times, dtype=float)).reshape(-1, *([1] * (values.ndim - 1)))
        slopes = np.diff(values, axis=0) / h
        out[1:-1] = 2.0 * (slopes[1:] - slopes[:-1]) / (h[1:] + h[:-1])
        out[0], out[-1] = out[1], out[-2]
    return out


def _check_force(name: str, value: FloatArray | None, n: int) -> FloatArray:
    if value is None:
        return np.zeros((n, 3))
    array = np.asarray(value, dtype=float)
    if array.shape != (n, 3) or not np.all(np.isfinite(array)):
        raise InvalidProblemError(name, f"expected finite ({n}, 3), got {array.shape}")
    return array


_NEXT, _AFTER = np.array([1, 2, 0]), np.array([2, 0, 1])  # the columns after each, cyclic


def _cross(a: FloatArray, b: FloatArray) -> FloatArray:
    """Row-wise ``a x b`` of (n, 3) arrays, ``a_{i+1} b_{i+2} - a_{i+2} b_{i+1}``:
    ``np.cross``'s products and differences, the same numbers, in a third of its time
    (its general-axis set-up was a fifth of the multi-body ZMP's)."""
    return a[:, _NEXT] * b[:, _AFTER] - a[:, _AFTER] * b[:, _NEXT]


def multibody_zmp(
    robot: RobotModel,
    trajectory: JointTrajectory,
    hand_force: FloatArray | None = None,
    hand_point: FloatArray | None = None,
) -> ZmpTrace:
    """ZMP of ``trajectory`` from the full rigid-body model.

    Args:
        hand_force: (n, 3) total force ON the robot from the object (N), or None.
        hand_point: (n, 3) where it acts (m), e.g. the midpoint of the hands.
    """
    times, q = trajectory.times, trajectory.q
    n = times.size
    if n < 3:
        raise InvalidProblemError("trajectory", "need at least 3 samples to differentiate")
    force = _check_force("hand_force", hand_force, n)
    point = _check_force("hand_point", hand_point, n)
    model = robot.model
    data = _data(robot)
    h = trajectory.intervals[:, None]  # (n-1, 1): the grid may be non-uniform
    steps = trajectory.displacements(model) / h  # (n-1, nv) mean velocities
    velocity = np.empty((n, model.nv))  # second-order accurate on a non-uniform grid
    velocity[1:-1] = (h[1:] * steps[:-1] + h[:-1] * steps[1:]) / (h[1:] + h[:-1])
    velocity[0], velocity[-1] = steps[0], steps[-1]
    acceleration = np.empty((n, model.nv))
    acceleration[1:-1] = 2.0 * (steps[1:] - steps[:-1]) / (h[1:] + h[:-1])
    acceleration[0], acceleration[-1] = acceleration[1], acceleration[-2]
    mass, gravity = _mass_gravity(model)
    com = np.empty((n, 3))
    linear_rate = np.empty((n, 3))
    l_dot = np.empty((n, 3))
    for k in range(n):
        pin.computeCentroidalMomentumTimeVariation(model, data, q[k], velocity[k], acceleration[k])
        com[k] = data.com[0]
        rate = data.dhg  # one conversion of the momentum rate, both parts read from it
        linear_rate[k] = rate.linear
        l_dot[k] = rate.angular
    com_acc = linear_rate / mass
    total = linear_rate + np.array([0.0, 0.0, mass * gravity])
    f_feet = total - force
    tau = _cross(com, total) + l_dot - _cross(point, force)
    if np.any(f_feet[:, 2] <= 0.0):
        k = int(np.argmax(f_feet[:, 2] <= 0.0))
        raise InvalidProblemError(
            "trajectory", f"feet would pull on the floor at t={times[k]:.3f} s"
        )
    zmp = np.column_stack([-tau[:, 1] / f_feet[:, 2], tau[:, 0] / f_feet[:, 2]])
    return ZmpTrace(
        times=times.copy(), zmp=zmp, com=com, com_acceleration=com_acc, angular_momentum_rate=l_dot
    )


def point_mass_zmp(
    com: FloatArray,
    com_acceleration: FloatArray,
    gravity: float,
    mass: float,
    hand_force: FloatArray | None = None,
    hand_height: float = 0.0,
) -> FloatArray:
    """(n, 2) ZMP of the point-mass model: ``c - c_z c̈ / g + z_h f / (m g)``.

    ``hand_force`` (n, 3) is the force ON the robot (only x, y are used).
    """
    com = np.asarray(com, dtype=float)
    acc = np.asarray(com_acceleration, dtype=float)
    force = _check_force("hand_force", hand_force, com.shape[0])
    return (
        com[:, :2]
        - com[:, 2:3] * acc[:, :2] / gravity
        + hand_height * force[:, :2] / (mass * gravity)
    )


def zmp_error(
    robot: RobotModel,
    trajectory: JointTrajectory,
    point_mass_com: FloatArray,
    hand_force: FloatArray | None = None,
    hand_point: FloatArray | None = None,
) -> tuple[FloatArray, ZmpTrace]:
    """``zmp_multibody - zmp_point_mass`` (n, 2) and the multi-body trace.

    ``point_mass_com`` (n, 3) is the torso layer's point mass at the
    trajectory's times; its acceleration is taken with the same second
    differences as the whole body's, and the hand force acts at the height
    of ``hand_point``.
    """
    trace = multibody_zmp(robot, trajectory, hand_force, hand_point)
    com = np.asarray(point_mass_com, dtype=float)
    if com.shape != trace.com.shape:
        raise InvalidProblemError("point_mass_com", f"expected shape {trace.com.shape}")
    mass, gravity = _mass_gravity(robot.model)
    acc = finite_difference_acceleration(com, trajectory.times)
    point = _check_force("hand_point", hand_point, com.shape[0])
    force = _check_force("hand_force", hand_force, com.shape[0])
    predicted = com[:, :2] - com[:, 2:3] * acc[:, :2] / gravity
    predicted = predicted + point[:, 2:3] * force[:, :2] / (mass * gravity)
    return trace.zmp - predicted, trace


def lipm_com_for_zmp(
    zmp: FloatArray,
    period: float,
    height: float,
    gravity: float,
    start: FloatArray,
    end: FloatArray,
) -> FloatArray:
    """Point-mass CoM (n, 2) whose ZMP is exactly ``zmp`` (n, 2) on the sample grid.

    Solves the boundary-value problem ``c_k - (h / g) (c_{k+1} - 2 c_k + c_{k-1}) / T^2
    = zmp_k`` for k = 1..n-2 with ``c_0 = start`` and ``c_{n-1} = end`` (a banded
    solve). A non-causal stand-in for the torso layer, used to exercise the
    multi-body correction loop on its own; the torso layer plugs in instead.
    """
    import scipy.linalg

    zmp = np.asarray(zmp, dtype=float)
    n = zmp.shape[0]
    a = -height / (gravity * period**2)
    bands = np.zeros((3, n))
    bands[1] = 1.0 - 2.0 * a
    bands[0, 1:] = a
    bands[2, :-1] = a
    bands[1, 0] = bands[1, -1] = 1.0
    bands[0, 1] = 0.0  # row 0 is c_0 = start
    bands[2, -2] = 0.0  # row n-1 is c_{n-1} = end
    rhs = zmp.copy()
    rhs[0], rhs[-1] = start, end
    return scipy.linalg.solve_banded((1, 1), bands, rhs)


@dataclass(frozen=True, kw_only=True)
class CorrectionRound:
    """One pass of the Sec. VII loop: reference used, torso CoM, whole-body ZMP.

    ``tracking_error`` is ``zmp_multibody - zmp_d`` (n, 2) and
    ``model_error`` is ``zmp_multibody - zmp_point_mass`` (n, 2), m.
    """

    zmp_reference: FloatArray
    com: FloatArray
    trajectory: JointTrajectory
    tracking_error: FloatArray
    model_error: FloatArray
    valid: bool

    @property
    def max_tracking_error(self) -> float:
        """Worst |zmp_mb - zmp_d| (m) over interior samples (the two end samples
        use one-sided differences)."""
        return float(np.abs(self.tracking_error[1:-1]).max())


def correct_zmp_reference(
    zmp_desired: FloatArray,
    solve_torso,
    solve_joints,
    robot: RobotModel,
    rounds: int = 2,
) -> list[CorrectionRound]:
    """Iterate: torso from the reference, joints from the torso, then offset the
    plan's ZMP by the multi-body model error: ``ref_{i+1} = zmp_d - (zmp_mb,i - zmp_pm,i)``
    (a fixed-point iteration on ``zmp_mb(ref) = zmp_d``).

    Args:
        zmp_desired: (n, 2) the plan's ZMP at the trajectory's samples.
        solve_torso: ``reference (n, 2) -> com (n, 3)``, the torso layer.
        solve_joints: ``com (n, 3) -> HorizonSolution``, the whole-body IK.
        rounds: corrections after the first solve (the result has rounds + 1 entries).
    """
    zmp_desired = np.asarray(zmp_desired, dtype=float)
    reference = zmp_desired.copy()
    out = []
    for _ in range(rounds + 1):
        com = solve_torso(reference)
        solution = solve_joints(com)
        model_error, trace = zmp_error(robot, solution.trajectory, com)
        out.append(
            CorrectionRound(
                zmp_reference=reference,
                com=com,
                trajectory=solution.trajectory,
                tracking_error=trace.zmp - zmp_desired,
                model_error=model_error,
                valid=solution.report.valid,
            )
        )
        reference = zmp_desired - model_error
    return out
