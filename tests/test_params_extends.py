"""Parameter files that extend another, a closed set of validation kinds, and every platform through libmb."""

import dataclasses
import math

import numpy as np
import pytest

import motionbase as mb
from motionbase.core import params as params_module
from motionbase.core.params import KINDS, ParameterError, _check_value, param, section


def _write(path, text):
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


def test_extends_a_preset_gives_only_what_differs(tmp_path):
    child = _write(tmp_path / "heavy.toml", 'extends = "paper"\n\n[payload]\nmass = 4200.0\n')
    assert mb.Params.from_toml(child) == mb.Params.preset("paper").replace(**{"payload.mass": 4200.0})


def test_extends_a_relative_path_and_chains(tmp_path):
    params = mb.Params.preset("paper")
    _write(tmp_path / "base" / "mid.toml", 'extends = "paper"\ngravity = 9.80665\n[motor]\nresistance = 0.6\n')
    child = _write(tmp_path / "child.toml", 'extends = "base/mid.toml"\n[motor]\ninductance = 0.0004\n')
    loaded = mb.Params.from_toml(child)
    expected = params.replace(**{"gravity": 9.80665, "motor.resistance": 0.6, "motor.inductance": 0.0004})
    assert loaded == expected
    assert loaded.motor.back_emf == params.motor.back_emf  # the rest of [motor] from the base


def test_arrays_replace_whole(params, tmp_path):
    child = _write(tmp_path / "c.toml", 'extends = "paper"\n[payload]\ncom_offset = [0.0, 0.0, -0.5]\n')
    assert mb.Params.from_toml(child).payload.com_offset == (0.0, 0.0, -0.5)


def test_extends_cycles_are_rejected(tmp_path):
    a = _write(tmp_path / "a.toml", 'extends = "b.toml"\n')
    _write(tmp_path / "b.toml", 'extends = "a.toml"\n')
    with pytest.raises(ParameterError, match=r"b\.toml: extends: a cycle: .*a\.toml -> .*b\.toml -> .*a\.toml"):
        mb.Params.from_toml(a)
    itself = _write(tmp_path / "self.toml", 'extends = "self.toml"\n')
    with pytest.raises(ParameterError, match="a cycle"):
        mb.Params.from_toml(itself)


@pytest.mark.parametrize(
    "base, message",
    [
        ('"papr"', r"c\.toml: extends: no preset 'papr' \(did you mean 'paper'\?\)"),
        ('"nowhere.toml"', r"nowhere\.toml: cannot read"),
        ("3", r"c\.toml: extends: must be a preset name or a path"),
        ('""', r"c\.toml: extends: must be"),
    ],
)
def test_extends_errors_name_the_file(tmp_path, base, message):
    child = _write(tmp_path / "c.toml", f"extends = {base}\n")
    with pytest.raises(ParameterError, match=message):
        mb.Params.from_toml(child)


def test_a_bad_value_names_the_file_that_set_it(tmp_path):
    base = _write(tmp_path / "base.toml", 'extends = "paper"\n[motor]\nresistance = -1.0\n')
    child = _write(tmp_path / "child.toml", 'extends = "base.toml"\n[payload]\nmass = 4100.0\n')
    with pytest.raises(ParameterError) as error:
        mb.Params.from_toml(child)
    assert str(error.value) == f"{base}: motor.resistance: must be > 0, got -1.0 (extended by {child})"
    _write(child, 'extends = "base.toml"\n[motor]\nresistance = 0.4\n[payload]\nmass = -4.0\n')
    with pytest.raises(ParameterError, match=rf"^{child}: payload\.mass: must be > 0"):
        mb.Params.from_toml(child)


def test_unknown_key_in_an_extending_file(tmp_path):
    child = _write(tmp_path / "c.toml", 'extends = "paper"\n[motor]\nresistanse = 0.4\n')
    with pytest.raises(ParameterError, match=r"c\.toml: motor\.resistanse: unknown key \(did you mean 'resist"):
        mb.Params.from_toml(child)


# -- kinds ----------------------------------------------------------------------------------

BAD_VALUES = {
    "positive": 0.0,
    "nonnegative": -1.0,
    "real": math.inf,
    "limit": 0.0,
    "count": 0,
    "vector": [1.0, 2.0],
    "matrix": [[1.0, 0.0, 0.0]],
    "inertia": [[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, 1.0]],
    "range": [0.1, 0.2],
    "phases": [0.0, math.nan, 0.0],
    "positive_vector": [1.0, 0.0, 1.0],
    "stop_action": "parks",
}


@pytest.mark.parametrize("kind", sorted(KINDS))
def test_every_kind_rejects_a_bad_value(kind):
    assert kind in BAD_VALUES, f"add a bad value for the new kind {kind!r}"
    with pytest.raises(ParameterError, match="^x: must"):
        _check_value("x", BAD_VALUES[kind], kind)


def test_an_unknown_kind_is_a_programming_error():
    with pytest.raises(LookupError, match="unknown parameter kind 'postive' \\(did you mean 'positive'\\?\\)"):
        _check_value("x", -5.0, "postive")
    with pytest.raises(LookupError, match="postive"):

        @section
        class Misspelt:
            value: float = param("v", "-", "test", "postive")


def test_every_declared_field_has_a_known_kind():
    for cls in params_module.SECTIONS.values():
        for f in dataclasses.fields(cls):  # type: ignore[arg-type]
            assert f.metadata["kind"] in KINDS, f"{cls.__name__}.{f.name}"


# -- every platform through libmb's check -----------------------------------------------------


def test_every_platform_is_checked_by_libmb(params, monkeypatch):
    """Params' checks across keys are libmb's (mb_params_check), on every platform built: nothing remembered."""
    calls = []
    original = params_module._kernels.check_params
    monkeypatch.setattr(params_module._kernels, "check_params", lambda p: calls.append(p) or original(p))
    changed = params.replace(**{"payload.mass": 4100.0})
    assert len(calls) == 1 and np.array_equal(calls[0], changed.vector(params_module._kernels.PARAM_LAYOUT))
    for _ in range(2):  # a geometry that fails is refused every time
        with pytest.raises(ParameterError, match="workspace"):
            params.replace(**{"workspace.heave": [-0.9, 0.9]})
    assert len(calls) == 3
