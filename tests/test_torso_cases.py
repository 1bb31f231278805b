from pathlib import Path

import pytest

from wbmpc import ModelFileError
from wbmpc.torso_layer.cases import load_torso_cases

ROOT = Path(__file__).resolve().parents[1]


def test_benchmark_case_file_loads():
    cases = load_torso_cases(ROOT / "problems/torso/benchmark.toml")
    names = [c.name for c in cases]
    assert "nominal_walk" in names and "torso_bound_active" in names
    push = next(c for c in cases if c.name == "push_100N_reactive")
    assert push.prediction == "reactive"
    assert push.actual_force([5.0])[0, 0] == 100.0 and push.actual_force([0.0])[0, 0] == 0.0


@pytest.mark.parametrize(
    "text, field",
    [
        ('[[case]]\nname = "a"\nduration = 1.0\nstep_lenght = 0.2\n', "case[0].step_lenght"),
        ('[[case]]\nname = "a"\nduration = "long"\n', "case[0].duration"),
        ('[[case]]\nname = "a"\n', "case[0].duration"),
        ('[[case]]\nname = "a"\nduration = 1.0\nprediction = "psychic"\n', "case[0].prediction"),
        ("", "case"),
        ("case = []\n", "case"),
        # unknown keys are refused at the top level too, and reported first
        ('title = 1\n[[case]]\nname = "a"\nduration = 1.0\n', "title"),
        ("title = 1\n", "title"),
        ('[[case]]\nname = "a"\nduration = 1.0\nsteps = 2.0\n', "case[0].steps"),
    ],
)
def test_bad_case_files_name_the_field(tmp_path, text, field):
    path = tmp_path / "cases.toml"
    path.write_text(text)
    with pytest.raises(ModelFileError) as err:
        load_torso_cases(path)
    assert err.value.field == field and err.value.path == path


def test_a_case_the_robots_feet_cannot_take_is_named_or_left_out():
    """narrow_feet shrinks every sole edge by 4 cm: Talos's 6.7 cm half width takes it, the
    G1's 3.7 cm cannot; the benchmark over robots leaves it out and says why."""
    from wbmpc.core.errors import InvalidProblemError

    path = Path(__file__).resolve().parents[1] / "problems/torso/benchmark.toml"
    assert "narrow_feet" in {s.name for s in load_torso_cases(path, "talos")}
    with pytest.raises(InvalidProblemError) as caught:
        load_torso_cases(path, "g1")
    assert caught.value.field.endswith("].foot_shrink")
    unfit: list = []
    g1 = load_torso_cases(path, "g1", unfit)
    assert [name for name, _ in unfit] == ["narrow_feet"] and "no sole" in unfit[0][1]
    assert "narrow_feet" not in {s.name for s in g1} and len(g1) >= 5
