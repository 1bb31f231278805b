import pytest

from wbmpc import ModelFileError
from wbmpc.core.config import ModelFile


def test_talos_model_file_loads_with_typed_fields():
    model = ModelFile.load("talos")
    assert model.number("robot.mass", positive=True) == pytest.approx(90.27, abs=0.01)
    assert model.string("frames.left_sole") == "left_sole_link"


def test_missing_and_wrong_fields_name_file_and_field(tmp_path):
    path = tmp_path / "robot.toml"
    path.write_text('[robot]\nmass = -3.0\nname = 4\n[foot]\nsize = [1, "a"]\n')
    model = ModelFile.load(path)
    with pytest.raises(ModelFileError, match=r"robot\.mass.*> 0"):
        model.number("robot.mass", positive=True)
    with pytest.raises(ModelFileError, match=r"robot\.name"):
        model.string("robot.name")
    with pytest.raises(ModelFileError, match=r"robot\.height.*missing"):
        model.number("robot.height")
    with pytest.raises(ModelFileError, match=r"foot\.size"):
        model.numbers("foot.size")


def test_unknown_model_and_bad_toml(tmp_path):
    with pytest.raises(ModelFileError, match="shipped models"):
        ModelFile.load("asimo")
    bad = tmp_path / "bad.toml"
    bad.write_text("[robot\n")
    with pytest.raises(ModelFileError, match="not valid TOML"):
        ModelFile.load(bad)
