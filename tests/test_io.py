import json
import math
import os
import stat

import pytest

from mca_gym.io import atomic_write_json, atomic_write_text


def test_atomic_write_replaces_and_leaves_no_temp(tmp_path):
    target = tmp_path / "sub" / "f.txt"
    atomic_write_text(target, "one")
    atomic_write_text(target, "two")
    assert target.read_text() == "two"
    assert [p.name for p in target.parent.iterdir()] == ["f.txt"]
    assert stat.S_IMODE(os.stat(target).st_mode) & 0o044  # readable by others, not 0600


def test_failed_write_keeps_the_old_file(tmp_path):
    target = tmp_path / "f.json"
    atomic_write_json(target, {"a": 1})
    with pytest.raises(TypeError):
        atomic_write_json(target, {"a": object()})
    assert json.loads(target.read_text()) == {"a": 1}
    assert [p.name for p in tmp_path.iterdir()] == ["f.json"]


def test_non_finite_floats_become_null(tmp_path):
    target = atomic_write_json(tmp_path / "x.json", {"nan": math.nan, "inf": [math.inf, 1.0]})
    assert json.loads(target.read_text()) == {"nan": None, "inf": [None, 1.0]}
