"""``ParameterError``'s message: the parameter, its value, its unit and the rule."""

import pytest

from drake_lvdt.validation import ParameterError

# (name, value, rule, unit argument, message), the unit read off the name unless given.
CASES = [
    ("excitation_hz", 5.0, "is invalid: must be > 0", "",
     "excitation_hz = 5.0 Hz is invalid: must be > 0"),
    ("rms_v", -1.0, "is invalid: must be >= 0", "Vrms",
     "rms_v = -1.0 Vrms is invalid: must be >= 0"),
    ("codes_a", "non-finite samples", "is invalid: must be finite", None,
     "codes_a = 'non-finite samples' is invalid: must be finite"),
    ("current_a", 2.0, "is invalid", "", "current_a = 2.0 A is invalid"),
    ("decimation", 0, "is invalid: must be an integer >= 1", "",
     "decimation = 0 is invalid: must be an integer >= 1"),
]


@pytest.mark.parametrize("name, value, rule, unit, message", CASES)
def test_message_names_the_parameter_value_unit_and_rule(name, value, rule, unit, message):
    err = ParameterError(name, value, rule, unit)
    assert str(err) == message
    # the path of the dataclass in front keeps the unit, or its absence
    assert str(err.within("acquisition")) == "acquisition." + message
