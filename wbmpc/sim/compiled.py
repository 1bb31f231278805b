"""The executor's tick as one compiled call: :class:`CompiledExecutor` (paper Sec. VIII-B).

:class:`~wbmpc.sim.executor.BalanceExecutor` is the reference, in Python. This class runs
the same math per tick through :func:`~wbmpc.sim.run_kernel.tick_kernel` (numba) on
preallocated arrays and views of ``MjData``: Python's share of a tick is one kernel call,
``mj_subtreeVel``, the grippers (:class:`~wbmpc.sim.grasp.Grippers`, a state machine that
switches welds) and ``mj_step``; the kernel recomputes the correction maps itself when
``q_target`` moved past ``MAPS_TOLERANCE`` (Python does, for a model whose kinematics do
not compile: ``BalanceExecutor.maps_kinematics``). Per cycle the caller packs what
the ticks read of the plan into :class:`CycleArrays` once.

The filters' state lives in this class's arrays while it runs: :meth:`load` takes it
from the executor (after ticks of the reference, e.g. the settle), :meth:`store` gives
it back. numba compiles the kernel on first use and caches the machine code
(``NUMBA_CACHE_DIR``, else beside the sources): :func:`compile_notice` says whether a
run will compile. SI units.
"""

from __future__ import annotations

import math
import time
from dataclasses import astuple, dataclass

import mujoco
import numpy as np
from numba import types

from wbmpc.core.feet import SIDES
from wbmpc.core.geometry import FloatArray
from wbmpc.core.numba_cache import compile_notice as numba_notice
from wbmpc.sim import kernels as k
from wbmpc.sim import run_kernel as r
from wbmpc.sim import tick_kernel as a
from wbmpc.sim.arena import contact_layout, data_address, model_address, mujoco_functions
from wbmpc.sim.executor import MAPS_TOLERANCE, BalanceExecutor, CorrectionMaps, FeedbackState
from wbmpc.sim.grasp import GraspState
from wbmpc.sim.maps_kernels import maps_kinematics
from wbmpc.sim.run_kernel import KERNEL_SIGNATURE, tick_kernel
from wbmpc.sim.sensing import CONTACT_FORCE_MIN
from wbmpc.sim.support import RealSupport
from wbmpc.sim.tick_kernel import MAPS_KERNEL

CODES = {GraspState.OPEN: k.OPEN, GraspState.CLOSING: k.CLOSING, GraspState.GRASPED: k.GRASPED,
         GraspState.MISSED: k.MISSED, GraspState.OPENING: k.OPENING}  # fmt: skip
STATES = {code: state for state, code in CODES.items()}
_CODE_OF = {id(state): code for state, code in CODES.items()}  # members are singletons; an
# Enum's hash is Python code, twice a tick

#: Rows a support polygon is padded to (n p - b with n = 0, b = inf never binds).
POLYGON_ROWS = 8


@dataclass(frozen=True)
class CycleArrays:
    """A cycle's plan as the compiled ticks read it, one row per tick: ``rows`` (n,
    ``C_SIZE``: planned CoM, CoM velocity and ZMP (x, y), both planned sole frames
    (x, y, yaw) and both hands' planned forces ON the robot), ``polygons`` (n, K, 3:
    the support polygon's half-planes ``(n_x, n_y, b)``), ``q`` (n, nq: the planned
    configurations, Pinocchio's order); ``measured`` (n, ``T_SIZE``) is what the ticks
    measured for the runner's tallies (the margins to the planned and the real support,
    the ZMP error, the soles' margin; NaN where undefined or not ticked yet), which it
    reads once per cycle."""

    rows: FloatArray
    polygons: FloatArray
    q: FloatArray
    measured: FloatArray

    @classmethod
    def of(cls, com, velocity, zmp, feet, forces, polygons, q) -> CycleArrays:
        """From (n, 2) CoM, velocity and ZMP, (n, 2, 3) feet, (n, 2, 3) forces or None,
        n :class:`~wbmpc.core.geometry.ConvexPolygon` and (n, nq) configurations."""
        n = len(polygons)
        rows = np.zeros((n, k.C_SIZE))
        rows[:, k.C_COM : k.C_COM + 2] = com
        rows[:, k.C_VEL : k.C_VEL + 2] = velocity
        rows[:, k.C_ZMP : k.C_ZMP + 2] = zmp
        rows[:, k.C_FEET : k.C_FEET + 6] = np.asarray(feet).reshape(n, 6)
        if forces is not None:
            rows[:, k.C_FORCES : k.C_FORCES + 6] = np.asarray(forces).reshape(n, 6)
        size = max([POLYGON_ROWS, *(len(p.vertices) for p in polygons)])
        halfplanes = np.zeros((n, size, 3))
        halfplanes[:, :, 2] = np.inf
        packed: dict[int, np.ndarray] = {}  # a cycle shares few polygons
        for i, polygon in enumerate(polygons):
            rows_of = packed.get(id(polygon))
            if rows_of is None:
                normals, offsets = polygon.halfplanes
                rows_of = packed[id(polygon)] = np.column_stack([normals, offsets])
            halfplanes[i, : len(rows_of)] = rows_of
        measured = np.full((n, k.T_SIZE), np.nan)
        return cls(rows, halfplanes, np.ascontiguousarray(q, dtype=float), measured)


def compile_notice() -> str | None:
    """A line to show before the first tick when numba has no cached machine code for
    the kernels (it compiles then, several seconds); None when it is cached."""
    return numba_notice((tick_kernel, k.correction_maps, maps_kinematics), "the control tick")


def prepare_kernel(say=None) -> float:
    """Load the kernel's machine code now, compiling it if numba has none cached
    (``say(line)`` is told so first); returns the wall time it took (s). The maps'
    recompute and the runs' compiled check load beside the run (``tick_kernel.
    MAPS_KERNEL.start``, ``run_kernel.CHECKED_KERNEL.start``, once the caller's own
    compiles are done: numba compiles one function at a time)."""
    notice = compile_notice()
    if notice is not None and say is not None:
        say(notice)
    begin = time.perf_counter()
    vector, matrix, stack = types.float64[::1], types.float64[:, ::1], types.float64[:, :, ::1]
    ints = types.int64[::1]  # the maps' kinematics and algebra first (Python's recompute
    maps_kinematics.compile((vector, ints, ints, ints, stack, ints, ints, vector, matrix, ints,
                             stack, types.bool_[:, ::1], stack, matrix, stack, stack, vector,
                             matrix, stack))  # fmt: skip
    k.correction_maps.compile((vector, matrix, stack, ints, vector, vector, vector, vector))
    tick_kernel.compile(KERNEL_SIGNATURE)  # and MAPS_KERNEL's callees), then the tick
    return time.perf_counter() - begin


class CompiledExecutor:
    """Runs :class:`BalanceExecutor`'s tick through :func:`tick_kernel` (same results).

    ``foot`` (front, back, half width; m) is the sole margin's, and the executor's
    ``config.sole_loaded`` (N) the load it and the feet drift skip a sole under
    (``loop.closed_loop.ClosedLoop.sole_margin``). With a ``support``, each tick also
    measures :meth:`RealSupport.measure <wbmpc.sim.support.RealSupport.measure>`'s
    margin (``rec[O_REAL_MARGIN]``) where MuJoCo's contacts can be read from the kernel
    (:mod:`wbmpc.sim.arena`; :attr:`measures_support` says so; else the caller
    measures); the caller hands the support the loads' switches (``O_REAL_SWITCH``)
    and the margins (``CycleArrays.measured``). ``direct``: the kernel calls
    ``mj_subtreeVel`` and ``mj_step`` itself (:func:`~wbmpc.sim.arena.mujoco_functions`;
    :attr:`direct` says whether it could), not Python between two calls; the same
    functions on the same data, without the bindings' wrappers (whose error handling
    it then lacks: a MuJoCo error ends the process instead of raising)."""

    def __init__(self, executor: BalanceExecutor, foot: tuple[float, float, float],
                 support: RealSupport | None = None, direct: bool = True):  # fmt: skip
        ex, c = executor, executor.config
        self.executor = ex
        self.model, self.data = ex.scene.model, ex.data
        nq, nv = ex.robot.model.nq, ex.robot.model.nv
        if nq != nv + 1 or ex.robot.model.joints[1].shortname() != "JointModelFreeFlyer":
            raise ValueError(f"expected a free flyer and 1-DoF joints, got nq {nq}, nv {nv}")
        imp = c.impedance
        p = np.zeros(k.P_SIZE)
        p[[k.P_DT, k.P_OMEGA, k.P_K_DCM, k.P_K_ZMP, k.P_K_LEAK, k.P_MAX_OFFSET]] = (
            c.control_period, c.stabilizer.omega, c.stabilizer.k_dcm, c.stabilizer.k_zmp,
            c.stabilizer.k_leak, c.stabilizer.max_offset,
        )  # fmt: skip
        p[k.P_MASS : k.P_MASS + 3] = imp.mass
        p[k.P_DAMPING : k.P_DAMPING + 3] = imp.damping
        p[k.P_STIFFNESS : k.P_STIFFNESS + 3] = imp.stiffness
        p[[k.P_MAX_HORIZONTAL, k.P_MAX_VERTICAL, k.P_ZMP_FILTER]] = (
            imp.max_horizontal_offset, imp.max_vertical_offset, c.zmp_filter_time
        )  # fmt: skip
        p[[k.P_CONTACT_MIN, k.P_SOLE_LOADED, k.P_MAPS_TOLERANCE]] = (
            CONTACT_FORCE_MIN, c.sole_loaded, MAPS_TOLERANCE
        )  # fmt: skip
        p[k.P_FOOT : k.P_FOOT + 3] = foot
        p[k.P_HAND_DAMPING] = c.hand_damping
        p[[k.P_SUPPORT_CLAMP, k.P_SUPPORT_MARGIN]] = (
            float(c.stabilizer.clamp_to_support), c.stabilizer.support_margin
        )  # fmt: skip
        p[k.P_CLAMP_SOLE : k.P_CLAMP_SOLE + 3] = c.stabilizer.sole
        g = c.grasp
        p[k.P_GRASP : k.P_GRASP + 4] = (
            g.finger_stiffness, g.force_threshold, g.capture_distance, g.settled_error
        )  # fmt: skip
        fingers = {side: ex.grasp.finger_actuators(side) for side in SIDES}
        if max(len(a) for a in fingers.values()) > k.MAX_FINGERS:  # Grippers.apply every tick
            p[k.P_PYTHON_GRIPPERS] = 1.0
        for n, side in enumerate(SIDES):
            hand, at = g.hands[side], k.P_GRIPPERS + k.P_GRIPPER_SIZE * n
            count = min(len(hand.joints), k.MAX_FINGERS)
            p[at : at + 5] = (hand.open[0], hand.closed[0], hand.contact, hand.opening, count)
            p[at + 5 : at + 5 + count] = hand.open[:count]
            p[at + 5 + k.MAX_FINGERS : at + 5 + k.MAX_FINGERS + count] = hand.closed[:count]
        lay = ex.sensors.layout()
        for n, side in enumerate(SIDES):
            p[k.P_WEIGHT + 3 * n : k.P_WEIGHT + 3 * n + 3] = lay.hand_weight[side]
        self.P = p
        ind = np.zeros(k.I_CTRL + nv - 6, dtype=np.int64)
        for n, side in enumerate(SIDES):
            ind[k.I_SOLE_FORCE + n], ind[k.I_SOLE_TORQUE + n] = (
                lay.sole_force[side], lay.sole_torque[side]
            )  # fmt: skip
            ind[k.I_WRIST_FORCE + n], ind[k.I_WRIST_TORQUE + n] = (
                lay.wrist_force[side], lay.wrist_torque[side]
            )  # fmt: skip
            ind[k.I_SOLE_SITE + n], ind[k.I_WRIST_SITE + n] = (
                lay.sole_site[side], lay.wrist_site[side]
            )  # fmt: skip
            ind[k.I_HAND_SITE + n], ind[k.I_WRIST_BODY + n] = (
                lay.hand_site[side], lay.wrist_body[side]
            )  # fmt: skip
            ind[k.I_LEGS + 6 * n : k.I_LEGS + 6 * n + 6] = ex.leg_columns[side]
            ind[k.I_ARMS + 7 * n : k.I_ARMS + 7 * n + 7] = ex.arm_columns[side]
        ind[k.I_ROOT] = lay.root
        grippers = ex.grasp.layout()
        sites = len(grippers["left"][4])
        if sites > k.MAX_SITES:
            raise ValueError(f"{sites} grasp sites: the compiled tick handles {k.MAX_SITES}")
        ind[k.I_HANDLES] = sites
        for n, side in enumerate(SIDES):
            qpos, dof, actuator, hand, handles = grippers[side]
            ind[k.I_GRIPPER + 4 * n : k.I_GRIPPER + 4 * n + 4] = (qpos, dof, actuator, hand)
            actuators = fingers[side][: k.MAX_FINGERS]
            start = k.I_FINGERS + k.MAX_FINGERS * n
            ind[start : start + len(actuators)] = actuators
            at = k.I_HANDLES + 1 + k.MAX_SITES * n
            ind[at : at + sites] = handles
        ind[k.I_CTRL :] = ex.joints.ctrl_index
        layout = None if support is None else contact_layout(self.data)
        if layout is not None:
            ind[k.I_FLOOR] = support.floor
            ind[k.I_SOLE_GEOM : k.I_SOLE_GEOM + 2] = support.sole_geoms
            ind[k.I_REAL_FORCE : k.I_REAL_FORCE + 2] = support.force_adr
            ind[k.I_REAL_TORQUE : k.I_REAL_TORQUE + 2] = support.torque_adr
            ind[k.I_REAL_SITE : k.I_REAL_SITE + 2] = support.sites
        self.support, self.measures_support = support, layout is not None
        self.ind = ind
        self.S = np.zeros(k.S_SIZE)
        self.M = np.zeros(k.maps_size(nq, nv))
        self.rec = np.zeros(k.O_SIZE)
        self.q_target = np.zeros(nq)
        self._nq, self._nv = nq, nv
        # The kernel's arrays by address: these never move (written in place only), nor
        # do MjData's buffers while ``data`` lives; a cycle's are set by use.
        d, addr = self.data, np.zeros(r.R_SIZE, dtype=np.int64)
        arrays = [(a.A_S, self.S, False), (a.A_M, self.M, True), (a.A_P, self.P, False),
                  (a.A_IND, self.ind, True), (a.A_REC, self.rec, False),
                  (a.A_QT, self.q_target, False), (a.A_SENSORDATA, d.sensordata, True),
                  (a.A_SITE_XPOS, d.site_xpos, False), (a.A_SITE_XMAT, d.site_xmat, False),
                  (a.A_SUBTREE_COM, d.subtree_com, False),
                  (a.A_SUBTREE_LINVEL, d.subtree_linvel, False), (a.A_XPOS, d.xpos, False),
                  (a.A_CTRL, d.ctrl, True), (a.A_QPOS, d.qpos, True),
                  (a.A_QFRC, d.qfrc_applied, True)]  # fmt: skip
        for at, array, sized in arrays:
            dtype = np.int64 if at == a.A_IND else np.float64
            if not (array.flags.c_contiguous and array.dtype == dtype):
                raise ValueError(f"array {at} of the compiled tick: expected contiguous {dtype}")
            addr[at] = array.ctypes.data
            if sized:
                addr[at + 1] = array.size
        addr[a.A_NQ], addr[a.A_NSITE], addr[a.A_NBODY] = nq, self.model.nsite, self.model.nbody
        addr[r.R_COUNT] = 1  # one tick a call unless a run asks for more (tick's count)
        if layout is not None:
            addr[a.A_DATA] = data_address(d)
            addr[a.A_LAYOUT : a.A_LAYOUT + 8] = astuple(layout)
        functions = mujoco_functions() if direct else None
        self.direct = functions is not None  # MuJoCo called from the kernel (see tick)
        if functions is not None:
            addr[a.A_MJ_STEP], addr[a.A_MJ_SUBTREE] = functions
            addr[a.A_MODEL], addr[a.A_MJDATA] = model_address(self.model), data_address(d)
            addr[a.A_SUBSTEPS] = ex.substeps
        kinematics = ex.maps_kinematics  # the kernel recomputes stale maps (else Python)
        if kinematics is not None:
            kin_arrays = kinematics.arrays()
            for n, array in enumerate(kin_arrays):
                if not array.flags.c_contiguous:
                    raise ValueError(f"the maps' kinematics array {n} is not contiguous")
                addr[a.A_KIN + n] = array.ctypes.data
            addr[a.A_NJOINTS] = kin_arrays[0].size
        addr[a.A_SELF] = addr.ctypes.data
        #: The kernel recomputes stale maps itself once MAPS_KERNEL is loaded (the model's
        #: kinematics compile); False: always Python (the same numbers).
        self.kernel_maps = kinematics is not None
        self.addr = addr
        self._cycle: CycleArrays | None = None  # the cycle whose addresses addr holds
        self._ticks = 0  # its rows
        self._substeps = ex.substeps
        self.grasp_before: dict | None = None  # the grippers' states before the last tick
        self.quiet = 0  # the last call's ticks done in the kernel before the pending one

    # -- the filters' state ------------------------------------------------------------
    def load(self) -> None:
        """Take the executor's filters (:meth:`BalanceExecutor.feedback_state`) over."""
        f, S = self.executor.feedback_state(), self.S
        S[k.S_OFFSET : k.S_OFFSET + 2] = f.com_offset
        for n in range(2):
            o = k.S_IMPEDANCE + 6 * n
            S[o : o + 3], S[o + 3 : o + 6] = f.hand_offsets[n], f.hand_velocities[n]
        S[k.S_FILTER : k.S_FILTER + 3] = (0.0, 0.0, 0.0) if f.zmp_filtered is None else (
            *f.zmp_filtered, 1.0)  # fmt: skip
        S[k.S_COM : k.S_COM + 2] = f.com
        S[k.S_MAPS_VALID] = 0.0
        if self.support is not None:
            S[k.S_REAL_LOADED : k.S_REAL_LOADED + 2] = self.support.loaded
        if f.maps is not None:
            self._write_maps(f.maps[0], f.maps[1])
            S[k.S_COM : k.S_COM + 2] = f.com

    def store(self) -> None:
        """Give the filters back to the executor (:meth:`BalanceExecutor.set_feedback_state`)."""
        S = self.S
        hands = [S[k.S_IMPEDANCE + 6 * n : k.S_IMPEDANCE + 6 * n + 6] for n in range(2)]
        maps = None
        if S[k.S_MAPS_VALID]:  # (the kernel may have recomputed them: read from M)
            maps = (self.M[k.M_Q : k.M_Q + self._nq].copy(), self._maps_of_arrays())
        filtered = (float(S[k.S_FILTER]), float(S[k.S_FILTER + 1])) if S[k.S_FILTER + 2] else None
        self.executor.set_feedback_state(FeedbackState(
            com_offset=S[k.S_OFFSET : k.S_OFFSET + 2].copy(),
            hand_offsets=np.array([h[:3] for h in hands]),
            hand_velocities=np.array([h[3:] for h in hands]),
            zmp_filtered=filtered, maps=maps, com=S[k.S_COM : k.S_COM + 2].copy(),
        ))  # fmt: skip

    def _write_maps(self, q: FloatArray, maps: CorrectionMaps) -> None:
        M, nq = self.M, self._nq
        M[k.M_COM : k.M_COM + 2] = maps.com
        M[k.M_GAIN : k.M_GAIN + 4] = maps.shift_per_com.ravel()
        for n, side in enumerate(SIDES):
            M[k.M_LEGS + 12 * n : k.M_LEGS + 12 * n + 12] = maps.legs_per_shift[side].ravel()
            M[k.M_ARMS + 21 * n : k.M_ARMS + 21 * n + 21] = maps.arm_per_hand_move[side].ravel()
        M[k.M_Q : k.M_Q + nq] = q
        M[k.M_Q + nq :] = maps.com_jacobian.ravel()
        self.S[k.S_COM : k.S_COM + 2] = maps.com
        self.S[k.S_MAPS_VALID] = 1.0

    def _recompute_maps(self) -> None:
        """The maps at ``q_target`` (``BalanceExecutor.maps_jacobians``: the compiled
        kinematics, or Pinocchio's for a model they do not take), then the algebra
        compiled: the kernel's arithmetic, for the ticks before MAPS_KERNEL is loaded."""
        com, jcom, jacobians = self.executor.maps_jacobians(self.q_target)
        jcom = np.ascontiguousarray(jcom)  # Eigen's column-major: one signature compiled
        k.correction_maps(com, jcom, jacobians, self.ind, self.P, self.q_target, self.M, self.S)

    def _maps_of_arrays(self) -> CorrectionMaps:
        M, nq, nv = self.M, self._nq, self._nv
        legs = {s: M[k.M_LEGS + 12 * n : k.M_LEGS + 12 * n + 12].reshape(6, 2).copy()
                for n, s in enumerate(SIDES)}  # fmt: skip
        arms = {s: M[k.M_ARMS + 21 * n : k.M_ARMS + 21 * n + 21].reshape(7, 3).copy()
                for n, s in enumerate(SIDES)}  # fmt: skip
        jacobian = M[k.M_Q + nq : k.M_Q + nq + 2 * nv].reshape(2, nv).copy()
        gain = M[k.M_GAIN : k.M_GAIN + 4].reshape(2, 2).copy()
        return CorrectionMaps(
            com=M[k.M_COM : k.M_COM + 2].copy(),
            com_jacobian=jacobian,
            shift_per_com=gain,
            legs_per_shift=legs,
            arm_per_hand_move=arms,
        )

    # -- the tick ------------------------------------------------------------------------
    def set_correction(self, correction) -> None:
        """Each hand's world offset (m) for Eq. 9 to move it by (with HANDS_CORRECTION)."""
        for n, side in enumerate(SIDES):
            self.S[k.S_CORRECTION + 3 * n : k.S_CORRECTION + 3 * n + 3] = correction[side]

    def use(self, cycle: CycleArrays) -> None:
        """Point the kernel at ``cycle``'s arrays (kept referenced while in use): cycle
        work, done by the runner before the cycle's first tick (else by that tick)."""
        for array in (cycle.rows, cycle.polygons, cycle.q, cycle.measured):
            if not (array.flags.c_contiguous and array.dtype == np.float64):
                raise ValueError("the cycle's arrays must be contiguous float64")
        if cycle.measured.shape != (cycle.rows.shape[0], k.T_SIZE):
            raise ValueError(f"measured {cycle.measured.shape}: expected one row per tick")
        addr = self.addr
        addr[a.A_MEASURED] = cycle.measured.ctypes.data
        addr[a.A_ROWS], addr[a.A_POLYGONS], addr[a.A_Q] = (
            cycle.rows.ctypes.data, cycle.polygons.ctypes.data, cycle.q.ctypes.data
        )  # fmt: skip
        addr[a.A_POLYGONS + 1], addr[a.A_TICKS] = cycle.polygons.shape[1], cycle.rows.shape[0]
        self._take_maps_kernel()  # once it is loaded beside the run (else Python's)
        self._cycle, self._ticks = cycle, cycle.rows.shape[0]

    def tick(self, flags: int, hands: int, i: int, cycle: CycleArrays, count: int = 1) -> bool:
        """Row ``i`` of ``cycle``: the targets, and unless TARGETS_ONLY the feedback,
        the grippers and the physics step (``rec`` then holds what it measured). True
        when the tick was executed; :attr:`grasp_before` is then the grippers' states
        before it where it changed one (``executor.grasp.state``), else None.

        ``count`` > 1: a run of up to ``count`` ticks in one call
        (:mod:`wbmpc.sim.run_kernel`, set up by :class:`~wbmpc.sim.tick_runs.TickRuns`):
        :attr:`quiet` ticks done in the kernel, then the pending tick ``i + quiet`` as
        above (``flags`` without UPDATE_DRIFT: the kernel adds it by the count)."""
        if cycle is not self._cycle:
            self.use(cycle)
        if not (0 <= i and i + count <= self._ticks and count >= 1):
            raise IndexError(f"ticks {i} to {i + count - 1} of a cycle of {self._ticks}")
        execute = not flags & k.TARGETS_ONLY
        self.grasp_before = None
        direct = self.direct
        if execute:  # the CoM velocity first (mj_subtreeVel), in the kernel when direct
            if direct:
                flags |= k.SUBTREE_VEL | k.STEP
            else:
                mujoco.mj_subtreeVel(self.model, self.data)
        if count > 1 and not (direct and execute):
            raise ValueError("a run of ticks needs MuJoCo called from the kernel and steps")
        state = self.executor.grasp.state
        left, right = _CODE_OF[id(state["left"])], _CODE_OF[id(state["right"])]
        hands |= (left << k.GRASP_SHIFT) | (right << (k.GRASP_SHIFT + 3))
        addr = self.addr
        addr[r.R_COUNT] = count
        try:
            code = tick_kernel(flags, hands, i, addr)
        finally:
            addr[r.R_COUNT] = 1
        self.quiet = int(addr[r.R_QUIET]) if count > 1 else 0
        i += self.quiet
        if code == k.MAPS_STALE:
            self._recompute_maps()
            if not execute:
                return False
            code = tick_kernel(k.EXECUTE_ONLY | (k.STEP if direct else 0), hands, i, addr)
        elif not execute:
            return False
        if code == k.GRASP_ENGAGES:  # a weld engages: the reference switches it, then steps
            before = dict(state)
            self.executor.grasp.apply(self.data)
            if state != before:
                self.grasp_before = before
            mujoco.mj_step(self.model, self.data, self._substeps)
            return True
        rec = self.rec
        new_left, new_right = rec[k.O_GRASP], rec[k.O_GRASP + 1]
        if new_left != left or new_right != right:
            self.grasp_before = dict(state)
            state["left"], state["right"] = STATES[int(new_left)], STATES[int(new_right)]
        if not direct:
            mujoco.mj_step(self.model, self.data, self._substeps)
        return True

    @property
    def recomputes_maps(self) -> bool:
        """The kernel recomputes stale maps itself (:data:`~wbmpc.sim.tick_kernel.
        MAPS_KERNEL` loaded, :attr:`kernel_maps`); else Python does, between two calls."""
        return self._take_maps_kernel()

    def _take_maps_kernel(self) -> bool:
        """MAPS_KERNEL's address into the kernel's slot once it is loaded (with
        :attr:`kernel_maps`); whether the slot holds one."""
        addr = self.addr
        if not addr[a.A_MAPS_FN] and self.kernel_maps:
            addr[a.A_MAPS_FN] = MAPS_KERNEL.address
        return bool(addr[a.A_MAPS_FN])

    @property
    def python_grippers(self) -> bool:
        """A hand has more fingers than the kernel drives: every tick returns GRASP_ENGAGES
        and Python runs the grippers (:meth:`~wbmpc.sim.grasp.Grippers.apply`)."""
        return bool(self.P[k.P_PYTHON_GRIPPERS])

    def set_drift(self, drift) -> None:
        """The feet drift (a :class:`~wbmpc.core.geometry.Pose2D`) until the next update."""
        S = self.S
        S[k.S_DRIFT : k.S_DRIFT + 3] = (drift.x, drift.y, drift.yaw)
        S[k.S_DRIFT + 3], S[k.S_DRIFT + 4] = math.cos(drift.yaw), math.sin(drift.yaw)

    @property
    def drift(self) -> tuple[float, float, float]:
        """The feet drift the last tick used (x, y, yaw)."""
        S = self.S
        return float(S[k.S_DRIFT]), float(S[k.S_DRIFT + 1]), float(S[k.S_DRIFT + 2])
