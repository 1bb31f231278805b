"""The package's exceptions, rooted at :class:`WbmpcError`.

Every error carries what went wrong as attributes, not only as text, so a
caller (the control loop, a test, a benchmark) can log it, count it and keep
the offending problem for debugging.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any


class WbmpcError(Exception):
    """Base class of every error raised by wbmpc."""


class InvalidProblemError(WbmpcError, ValueError):
    """A value handed to a layer is malformed (shape, NaN, geometry).

    Attributes:
        field: name of the offending field, e.g. ``"zmp_reference"``.
        reason: what was expected and what was found.
    """

    def __init__(self, field: str, reason: str):
        self.field = field
        self.reason = reason
        super().__init__(f"{field}: {reason}")


class FrameNotFoundError(InvalidProblemError):
    """A frame (or joint) name is not in the model; ``valid_names`` lists those that are."""

    def __init__(self, name: str, valid_names: list[str]):
        self.name = name
        self.valid_names = tuple(valid_names)
        super().__init__("frame", f"no frame {name!r}; valid frames: {list(valid_names)}")


class ModelFileError(WbmpcError, ValueError):
    """A model or scenario file is missing a field or holds a wrong value.

    Attributes:
        path: the file.
        field: dotted name of the field, e.g. ``"torso_layer.com_height"``.
        reason: what was expected.
    """

    def __init__(self, path: Path | str, field: str, reason: str):
        self.path = Path(path)
        self.field = field
        self.reason = reason
        super().__init__(f"{self.path}: {field}: {reason}")


class SolverError(WbmpcError):
    """A solver did not return a usable solution.

    Attributes:
        status: the solver's own status string.
        problem: the problem value that was being solved, kept for debugging.
        solver: backend name.
    """

    def __init__(self, solver: str, status: str, problem: Any = None, detail: str = ""):
        self.solver = solver
        self.status = status
        self.problem = problem
        msg = f"{solver} failed with status {status!r}"
        super().__init__(f"{msg}: {detail}" if detail else msg)


class InfeasibleProblemError(SolverError):
    """The solver proved (or strongly suspects) that the constraints cannot hold."""


class InvalidTrajectoryError(WbmpcError):
    """A joint horizon failed validation (limits, task residuals).

    Attributes:
        reasons: one line per violated check.
        solution: the rejected :class:`~wbmpc.wholebody.horizon.HorizonSolution`, kept
            for debugging.
    """

    def __init__(self, reasons: tuple[str, ...], solution: Any = None):
        self.reasons = tuple(reasons)
        self.solution = solution
        super().__init__("invalid joint trajectory: " + "; ".join(self.reasons))


class InvalidCommandError(WbmpcError, ValueError):
    """A teleoperation command is malformed.

    Attributes:
        field: offending field, e.g. ``"axes[1]"``.
        reason: what was expected.
        value: the value received.
    """

    def __init__(self, field: str, reason: str, value: object = None):
        self.field = field
        self.reason = reason
        self.value = value
        super().__init__(f"command {field}: {reason} (got {value!r})")


class NoJoystickError(WbmpcError):
    """No pad matching the configuration is connected."""


class InjectedSolverFailure(InfeasibleProblemError):
    """The failure a ``solver_failure`` fault injects into a replan."""

    def __init__(self, time: float):
        super().__init__("injected", "infeasible", detail="solver_failure fault")
        self.time = time


class TraceError(WbmpcError):
    """A trace is malformed, or a sample does not fit the schema.

    Attributes:
        field: the column, file or argument at fault, e.g. ``"zmp"`` or ``"trace.json"``.
        reason: what was expected and what was found.
    """

    def __init__(self, field: str, reason: str):
        self.field = field
        self.reason = reason
        super().__init__(f"trace {field}: {reason}")


class ViewerError(WbmpcError):
    """The 3-D view or an export cannot be made as asked (a missing optional package, no
    display for the viewer, a viewer process that failed)."""


class TeleopError(WbmpcError):
    """A live session cannot start as asked (no display, no keyboard without a viewer)."""


class SweepError(WbmpcError):
    """A sweep cannot run as asked (Ray missing or unreachable, no dashboard packages)."""
