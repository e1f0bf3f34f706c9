import pytest

from descriptors import DescriptorError
from descriptors.config import CONFIG_DIR, load_train_config


def _write(tmp_path, text):
    path = tmp_path / "c.yaml"
    path.write_text(text)
    return path


BASE = "name: x\narch: student\ndescriptor_dims: 64\nloss: basic\n"


def test_shipped_configs_load():
    names = {load_train_config(p).name for p in CONFIG_DIR.glob("*.yaml")}
    assert names == {"teacher128", "teacher128-long", "student64", "student64-nodistill", "hardnet64", "sosnet64",
                     "hynet64"}
    student, plain = load_train_config(CONFIG_DIR / "student64.yaml"), load_train_config(
        CONFIG_DIR / "student64-nodistill.yaml")
    # the two students differ only in the loss (and name/teacher/summary)
    for key in ("arch", "descriptor_dims", "steps", "batch_size", "lr", "seed", "patch_data_seed", "data"):
        assert getattr(student, key) == getattr(plain, key), key
    assert student.loss == "distill" and student.teacher == "teacher128" and plain.loss == "basic"


def test_unknown_key_did_you_mean(tmp_path):
    with pytest.raises(DescriptorError, match="unknown key 'stesp'.*did you mean 'steps'"):
        load_train_config(_write(tmp_path, BASE + "stesp: 3\n"))
    with pytest.raises(DescriptorError, match="unknown key 'data.textrues'.*did you mean 'textures'"):
        load_train_config(_write(tmp_path, BASE + "data:\n  textrues: 3\n"))


def test_bad_values(tmp_path):
    with pytest.raises(DescriptorError, match="loss = 'tripplet'.*did you mean 'triplet'"):
        load_train_config(_write(tmp_path, BASE.replace("basic", "tripplet")))
    with pytest.raises(DescriptorError, match="teacher"):
        load_train_config(_write(tmp_path, BASE.replace("basic", "distill")))
    with pytest.raises(DescriptorError, match="steps = 0"):
        load_train_config(_write(tmp_path, BASE + "steps: 0\n"))
    with pytest.raises(DescriptorError, match="missing key 'arch'"):
        load_train_config(_write(tmp_path, "name: x\ndescriptor_dims: 64\nloss: basic\n"))
    with pytest.raises(DescriptorError, match="not valid YAML"):
        load_train_config(_write(tmp_path, "name: [unclosed\n"))
    with pytest.raises(DescriptorError, match="not found"):
        load_train_config(tmp_path / "absent.yaml")


def test_quick_is_small():
    cfg = load_train_config(CONFIG_DIR / "teacher128.yaml").quick()
    assert cfg.steps <= 5 and cfg.batch_size <= 16 and cfg.data.textures <= 1
