"""The IK's values (wbmpc.wholebody.types): targets checked one by one or stacked."""

from __future__ import annotations

import numpy as np
import pytest

from wbmpc.core.errors import InvalidProblemError
from wbmpc.wholebody.types import IKTargets


def _stack(n: int, x0: float = 0.0) -> np.ndarray:
    poses = np.tile(np.eye(4), (n, 1, 1))
    poses[:, 0, 3] = x0 + 0.1 * np.arange(n)
    return poses


def _sequence(**changed):
    n = 3
    values = dict(left_sole=_stack(n), right_sole=_stack(n, 1.0), left_contact=np.ones(n),
                  right_contact=np.ones(n), com=np.zeros((n, 3)), torso_yaw=np.zeros(n),
                  left_hand=_stack(n, 2.0), right_hand=_stack(n, 3.0))  # fmt: skip
    values.update(changed)
    return IKTargets.sequence(**values)


def test_stacked_targets_are_the_targets_one_by_one():
    targets = _sequence()
    assert len(targets) == 3
    one = IKTargets(left_sole=_stack(3)[1], right_sole=_stack(3, 1.0)[1], left_contact=True,
                    right_contact=True, com=np.zeros(3), torso_yaw=0.0,
                    left_hand=_stack(3, 2.0)[1], right_hand=_stack(3, 3.0)[1])  # fmt: skip
    assert targets[1].close_to(one, 0.0)


@pytest.mark.parametrize("field", ["left_sole", "right_sole", "left_hand", "right_hand"])
def test_a_bad_pose_in_a_stack_is_named_by_its_field(field):
    bad = _stack(3)
    bad[2, :3, :3] *= 2.0  # not a rotation
    with pytest.raises(InvalidProblemError, match=field):
        _sequence(**{field: bad})
    bad = _stack(3)
    bad[0, 1, 3] = np.nan
    with pytest.raises(InvalidProblemError, match=field):
        _sequence(**{field: bad})
    with pytest.raises(InvalidProblemError, match=field):
        _sequence(**{field: np.eye(4)})  # one pose, not a stack


def test_stacks_of_different_lengths_are_refused():
    with pytest.raises(InvalidProblemError, match="rows"):
        _sequence(right_hand=_stack(2))
