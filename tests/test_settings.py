"""RunSettings: each choice validated with an error naming the field."""

from __future__ import annotations

import pytest

from wbmpc.core.errors import InvalidProblemError
from wbmpc.loop.settings import TICKS, RunSettings


def test_the_tick_is_compiled_by_default_and_single_or_python_on_request() -> None:
    assert RunSettings().tick == "compiled"
    assert RunSettings(tick="python").tick == "python"
    assert RunSettings(tick="single").tick == "single"
    assert TICKS == ("compiled", "single", "python")


@pytest.mark.parametrize("bad", ["numba", "", "Compiled", None])
def test_an_unknown_tick_is_refused_naming_the_field(bad) -> None:
    with pytest.raises(InvalidProblemError) as error:
        RunSettings(tick=bad)
    assert error.value.field == "tick"
    assert "compiled" in str(error.value) and "python" in str(error.value)
