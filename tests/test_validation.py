"""ikrl.validation: the checks of single settings that the env, the datasets and both configs share."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ikrl.validation import (
    is_int,
    is_real,
    require_bool,
    require_choice,
    require_int,
    require_known_keys,
    require_layer_sizes,
    require_real,
)


def test_numbers_are_python_or_numpy_scalars_but_never_bools():
    assert is_int(3) and is_int(np.int64(3)) and not is_int(True) and not is_int(np.bool_(True)) and not is_int(3.0)
    assert is_real(3) and is_real(np.float32(0.5)) and is_real(math.nan) and not is_real(False) and not is_real("1")


def test_values_come_back_as_plain_python():
    assert type(require_int("n", np.int32(4), 1)) is int
    assert type(require_real("x", np.float32(0.5))) is float
    assert type(require_bool("b", np.bool_(True))) is bool
    assert require_layer_sizes("h", [np.int64(8), 4]) == (8, 4)
    assert require_int("n", None, 1, allow_none=True) is None
    assert require_known_keys("c", {"a": 1}, ["a", "b"]) == {"a": 1}


@pytest.mark.parametrize(
    "check, message",
    [
        (lambda: require_int("SACConfig.batch_size", 0, 1), r"^SACConfig\.batch_size must be an int >= 1, got 0$"),
        (lambda: require_int("n_joints", 2.5, 1), r"^n_joints must be an int >= 1, got 2\.5$"),
        (lambda: require_int("seed", True, 0), r"^seed must be an int >= 0, got True$"),
        (lambda: require_int("threads", 0, 1, allow_none=True), r"^threads must be None or an int >= 1, got 0$"),
        (lambda: require_real("epsilon", 0.0, greater_than=0), r"^epsilon must be a finite number > 0, got 0\.0$"),
        (lambda: require_real("w", -1, at_least=0, note="0 = off"), r"^w must be a finite number >= 0 \(0 = off\)"),
        (lambda: require_real("bonus", math.inf), r"^bonus must be a finite number, got inf$"),
        (lambda: require_real("lr", "0.1"), r"^lr must be a finite number, got '0\.1'$"),
        (lambda: require_bool("normalize", 1), r"^normalize must be a bool, got 1$"),
        (lambda: require_choice("mode", "x", ("a", "b")), r"^mode must be one of \('a', 'b'\), got 'x'$"),
        (lambda: require_layer_sizes("h", (), non_empty=True), r"^h must be a non-empty sequence of positive ints"),
        (lambda: require_layer_sizes("h", [8, 0]), r"^h must be a sequence of positive ints, got \[8, 0\]$"),
        (
            lambda: require_known_keys("Cfg", {"b": 1, "gama": 0}, ["b", "gamma"]),
            r"^unknown Cfg keys \['gama'\]; known keys: \['b', 'gamma'\]$",
        ),
        (lambda: require_known_keys("Cfg", [("b", 1)], ["b"]), r"^Cfg must be a mapping, got list$"),
    ],
)
def test_messages_name_the_setting_and_the_value(check, message):
    with pytest.raises(ValueError, match=message):
        check()
