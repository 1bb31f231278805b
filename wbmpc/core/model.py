"""The robot and table model files (``models/<name>.toml``), read once into typed values.

:func:`load_model_file` reads a robot model file (``models/talos.toml``) into a
:class:`RobotModelFile`: one frozen section per TOML table, validated by the strict
schemas of :mod:`wbmpc.core.schema` (unknown keys and wrong types refused, constraints
checked, errors as ``ModelFileError(file, dotted field, reason)``). It is cached by
file, so the layers that need the file's numbers (the robot model, the object layer's
constants, the torso layer, the MuJoCo scene and executor) take this one value, or
the section they need, and none of them opens the file. The simulation's sections
(``[mujoco]``, ``[stabilizer]``, ``[hand_impedance]``, ``[executor]``, ``[grasp]``) are
in :mod:`wbmpc.core.model_sim`, the object layer's (``[gait]``, ``[footstep_region]``,
``[hands]``, ``[torso_workspace]``, ``[swing]``, ``[teleop]``) in
:mod:`wbmpc.core.model_object`. :func:`load_table_file` does
the same for a table file (``models/table.toml``).

Loading a model: one way. The robot itself (Pinocchio model, frames, posture, limits)
is :func:`wbmpc.core.robot.load_robot` (``wbmpc.load_robot("talos")``). Every typed
value read from a model file is built by its class method
``from_model_file(model_file)``, where ``model_file`` is a :class:`RobotModelFile`, a
shipped model's name (``"talos"``) or a ``.toml`` path, all resolved by
:func:`load_model_file`: ``RobotDescription``, ``IKSettings``, ``ObjectLayerConstants``,
``ExecutorConfig``, ``StabilizerGains``, ``ImpedanceGains``, ``GraspConfig``, and
the torso layer's ``CartTableParams`` and ``TorsoLayerSettings``, and
``TableConfig`` for a table file. There is no other loader and no alias.

Each field's meaning and source are documented in the shipped files; SI units
throughout (m, s, kg, N, rad).
"""

from __future__ import annotations

from functools import cache
from pathlib import Path
from typing import Annotated

from pydantic import Field, PrivateAttr, model_validator

from wbmpc.core.errors import ModelFileError
from wbmpc.core.model_object import (
    FootstepRegionSection,
    GaitSection,
    HandsSection,
    SwingSection,
    TeleopSection,
    TorsoWorkspaceSection,
)
from wbmpc.core.model_sim import (
    ExecutorSection,
    GraspSection,
    HandImpedanceSection,
    MujocoSection,
    StabilizerSection,
)
from wbmpc.core.model_workspaces import WorkspacesSection
from wbmpc.core.resources import models_dir
from wbmpc.core.schema import (
    Name,
    NonNegative,
    Numbers,
    Positive,
    Reason,
    Schema,
    Vec3,
    field_error,
    read_toml,
    validate,
)

Gain = Annotated[float, Field(gt=0.0, le=1.0)]
JointNames = Annotated[tuple[str, ...], Reason("expected joint names")]


class RobotSection(Schema):
    """``[robot]``: the URDF (and SRDF, if any) under example-robot-data's ``robots/``, the
    reference posture's name and the mass (kg).

    With an ``srdf`` the reference posture is its ``group_state`` named
    ``reference_posture``; without one, the model file's ``[posture]`` table.
    """

    name: Name
    urdf: Name
    reference_posture: Name
    mass: Positive
    srdf: Name | None = None


class AddedFrame(Schema):
    """``[[frames.added]]``: a frame the URDF lacks (e.g. a sole under the ankle), fixed to
    the body ``parent`` at ``position`` (m, in the parent's frame, same orientation). It is
    added to the Pinocchio model and, as a body without inertia, to the MuJoCo scene."""

    name: Name
    parent: Name
    position: Vec3


class FramesSection(Schema):
    """``[frames]``: the model's frame names of the soles, hands and torso."""

    left_sole: Name
    right_sole: Name
    left_hand: Name
    right_hand: Name
    torso: Name
    added: tuple[AddedFrame, ...] = ()


class ChainsSection(Schema):
    """``[chains]``: the joints of each leg (root to sole: the executor's pelvis shift) and of
    each arm (chest to hand: its hand corrections), in any order."""

    left_leg: JointNames
    right_leg: JointNames
    left_arm: JointNames
    right_arm: JointNames


class FootSection(Schema):
    """``[foot]``: the sole rectangle in the sole frame and half the stance width (m)."""

    front: Positive
    back: Positive
    half_width: Positive
    half_stance_width: Positive


class TorsoLayerSection(Schema):
    """``[torso_layer]``: the point mass, hand height and the receding-horizon QP."""

    com_height: Positive
    hand_height: NonNegative
    gravity: Positive
    qp_period: Positive
    qp_horizon: Positive
    qe: Positive
    qp_r: Positive
    slack_weight: Positive
    tick_qp_grid: Numbers  # (period s, steps) pairs of the QP re-solved every control tick
    tick_qp_r: Positive
    support_margin: NonNegative = 0.0  # m: the planned ZMP kept this far inside each support

    @model_validator(mode="after")
    def _a_tick_grid_over_the_horizon(self) -> TorsoLayerSection:
        pairs = self.tick_qp_grid
        if not pairs or len(pairs) % 2:
            raise field_error("tick_qp_grid", "expected (period, steps) pairs")
        total = 0.0
        for period, steps in zip(pairs[::2], pairs[1::2], strict=True):
            if not period > 0.0 or steps != int(steps) or steps < 1:
                raise field_error("tick_qp_grid", f"bad pair ({period}, {steps})")
            total += period * int(steps)
        if abs(total - self.qp_horizon) > 1e-9:
            raise field_error("tick_qp_grid", f"sums to {total} s, not qp_horizon")
        return self

    @property
    def tick_grid(self) -> tuple[float, ...]:
        """The tick QP's step periods (s), one per step, near first."""
        pairs = self.tick_qp_grid
        return tuple(p for p, n in zip(pairs[::2], pairs[1::2], strict=True) for _ in range(int(n)))


class LqPreviewSection(Schema):
    """``[lq_preview]``: the classical LQ preview law (period s, preview s, weights)."""

    period: Positive
    preview: Positive
    qe: Positive
    r: Positive


class WholeBodyIKSection(Schema):
    """``[wholebody_ik]``: the whole-body IK's settings, the one value its layer reads
    (``RobotDescription.ik``).

    Weights are per squared unit of task error (m^-2 or rad^-2); gains (in (0, 1]) are
    the fraction of a task error removed by one IK step; ``tikhonov_damping`` is added
    to the QP Hessian (rad^-2) and ``lm_damping`` multiplies the weighted squared task
    error (Levenberg-Marquardt). Horizon periods and durations in s; tolerances in m
    or rad.
    """

    chest_joints: JointNames
    chest_posture: Numbers
    held_joints: JointNames
    swing_foot_weight: Positive
    hand_weight: Positive
    hand_orientation_weight: Positive
    com_weight: Positive
    torso_orientation_weight: Positive
    posture_weight: Positive
    swing_foot_gain: Gain
    hand_gain: Gain
    com_gain: Gain
    torso_orientation_gain: Gain
    posture_gain: Gain
    tikhonov_damping: NonNegative
    lm_damping: NonNegative
    velocity_limit_scale: NonNegative
    horizon_period: Positive
    horizon_duration: NonNegative
    horizon_fine_duration: NonNegative
    horizon_coarse_period: Positive
    iterations_per_sample: Annotated[int, Field(ge=1)]
    stance_foot_tolerance: NonNegative
    swing_foot_tolerance: NonNegative
    hand_tolerance: NonNegative
    com_tolerance: NonNegative
    torso_orientation_tolerance: NonNegative
    joint_limit_tolerance: NonNegative
    chest_weight: Positive | None = None  # None: the chest is held at chest_posture
    # The chest's weight at samples with hand targets (a grasp, HANDS mode): one number,
    # or one per chest joint; None: chest_weight there too. Needs a free chest.
    manipulation_chest_weight: Positive | Numbers | None = None

    @property
    def chest_free(self) -> bool:
        """Whether the chest joints move (the posture task pulls them to the reference
        posture with ``chest_weight``) rather than being held at ``chest_posture`` (the
        paper's constant chest)."""
        return self.chest_weight is not None

    @property
    def chest_weight_with_hands(self) -> tuple[float, ...] | None:
        """The chest joints' posture weights (rad^-2) at IK samples where a hand has a
        target: ``manipulation_chest_weight``, else ``chest_weight`` (None: held)."""
        weight = self.manipulation_chest_weight
        if weight is None:
            weight = self.chest_weight
        if weight is None:
            return None
        if isinstance(weight, tuple):
            return weight
        return (float(weight),) * len(self.chest_joints)

    @model_validator(mode="after")
    def _a_manipulation_weight_per_free_chest_joint(self) -> WholeBodyIKSection:
        weight, name = self.manipulation_chest_weight, "manipulation_chest_weight"
        if weight is not None and self.chest_weight is None:
            raise field_error(name, "needs chest_weight (a free chest)")
        if isinstance(weight, tuple):
            if len(weight) != len(self.chest_joints):
                expected = f"expected 1 or {len(self.chest_joints)} numbers, got {len(weight)}"
                raise field_error(name, expected)
            if not all(w > 0.0 for w in weight):
                raise field_error(name, f"expected numbers > 0, got {list(weight)}")
        return self

    @model_validator(mode="after")
    def _a_grid_that_fits(self) -> WholeBodyIKSection:
        if self.horizon_coarse_period < self.horizon_period:
            raise field_error("horizon_coarse_period", "must be >= horizon_period")
        if self.horizon_fine_duration > self.horizon_duration:
            raise field_error("horizon_fine_duration", "must be <= horizon_duration")
        return self

    @model_validator(mode="after")
    def _a_posture_per_chest_joint(self) -> WholeBodyIKSection:
        if len(self.chest_posture) != len(self.chest_joints):
            expected = f"expected {len(self.chest_joints)} numbers, got {len(self.chest_posture)}"
            raise field_error("chest_posture", expected)
        return self


class RobotModelFile(Schema):
    """A robot model file (``models/talos.toml``): one typed section per table.

    ``path`` is the file it was read from (for error messages).
    """

    robot: RobotSection
    frames: FramesSection
    chains: ChainsSection
    foot: FootSection
    torso_layer: TorsoLayerSection
    lq_preview: LqPreviewSection
    gait: GaitSection
    wholebody_ik: WholeBodyIKSection
    mujoco: MujocoSection
    stabilizer: StabilizerSection
    hand_impedance: HandImpedanceSection
    footstep_region: FootstepRegionSection
    hands: HandsSection
    torso_workspace: TorsoWorkspaceSection
    swing: SwingSection
    teleop: TeleopSection
    executor: ExecutorSection
    grasp: GraspSection
    workspaces: WorkspacesSection | None = None  # [workspaces]: wbmpc workspaces only
    posture: dict[str, float] | None = None
    """``[posture]``: joint name -> rad of the reference posture when there is no SRDF
    (joints left out stay at 0)."""
    _path: Path = PrivateAttr(default=Path("<memory>"))

    @property
    def path(self) -> Path:
        return self._path

    @model_validator(mode="after")
    def _a_reference_posture(self) -> RobotModelFile:
        if self.robot.srdf is None and self.posture is None:
            raise field_error("posture", "required without robot.srdf (the reference posture)")
        if self.robot.srdf is not None and self.posture is not None:
            raise field_error("posture", "not allowed with robot.srdf (the SRDF holds it)")
        return self

    @model_validator(mode="after")
    def _one_preview(self) -> RobotModelFile:
        if abs(self.lq_preview.preview - self.torso_layer.qp_horizon) > 1e-9:
            reason = "must equal torso_layer.qp_horizon (same preview)"
            raise field_error("lq_preview.preview", reason)
        return self


class TableHandlesSection(Schema):
    """``[table.handles]``: the handle bars on the edge facing the robot (table frame, m)."""

    height: Positive
    x: float
    half_spacing: Positive
    radius: Positive
    half_length: Positive


class TableSection(Schema):
    """``[table]``: the table on casters, f = c v + b sign(v) per planar axis."""

    base_mass: Positive
    load_mass: NonNegative
    top_size: Vec3
    top_height: Positive
    initial_pose: Vec3
    damping: Vec3
    frictionloss: Vec3
    handles: TableHandlesSection


class TableModelFile(Schema):
    """A table model file (``models/table.toml``)."""

    table: TableSection
    _path: Path = PrivateAttr(default=Path("<memory>"))

    @property
    def path(self) -> Path:
        return self._path


def model_file_path(name_or_path: str | Path) -> Path:
    """``models/<name>.toml`` for a name, the path itself for a ``.toml`` path."""
    path = Path(name_or_path)
    if path.suffix != ".toml":
        path = models_dir() / f"{name_or_path}.toml"
    if not path.is_file():
        known = sorted(p.stem for p in models_dir().glob("*.toml"))
        raise ModelFileError(path, "<file>", f"not found; shipped models: {known}")
    return path


def load_model_file(model: RobotModelFile | str | Path = "talos") -> RobotModelFile:
    """The robot model file ``models/<name>.toml`` (or a ``.toml`` path), read once per
    file; an already loaded :class:`RobotModelFile` is returned as it is."""
    if isinstance(model, RobotModelFile):
        return model
    return _load(RobotModelFile, model_file_path(model))


def load_table_file(table: TableModelFile | str | Path = "table") -> TableModelFile:
    """The table model file ``models/<name>.toml`` (or a ``.toml`` path), read once per
    file; an already loaded :class:`TableModelFile` is returned as it is."""
    if isinstance(table, TableModelFile):
        return table
    return _load(TableModelFile, model_file_path(table))


def _load(schema: type[RobotModelFile] | type[TableModelFile], path: Path):
    stat = path.stat()
    return _cached(schema, path, stat.st_mtime_ns, stat.st_size)


@cache
def _cached(schema, path: Path, mtime_ns: int, size: int):
    """One validated value per path and file version (an edited file is read again)."""
    value = validate(schema, read_toml(path), path)
    value._path = path
    return value
