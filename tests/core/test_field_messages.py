"""One-line field checks: the value as the user wrote it, the caller's error class."""

import numpy as np
import pytest

from torchiso.core.messages import number, vector


class FieldError(ValueError):
    pass


@pytest.mark.parametrize("value, problem", [
    (True, "must be a number, got True"),
    ("3", "must be a number, got '3'"),
    (float("inf"), "must be finite, got inf"),
])
def test_number_refuses_in_one_line(value, problem):
    with pytest.raises(FieldError, match=f"^w: {problem}$"):
        number("w", value, FieldError)


def test_vector_names_the_entry():
    assert vector("c", [1, 2.5], 2) == (1.0, 2.5)
    with pytest.raises(ValueError, match=r"^c: must have 2 entries, got \[1\]$"):
        vector("c", [1], 2)
    with pytest.raises(ValueError, match=r"^c: must be a list of 2 numbers, got 'ab'$"):
        vector("c", "ab", 2)
    with pytest.raises(FieldError, match=r"^c\[1\]: must be finite, got nan$"):
        vector("c", (0.0, np.nan), 2, FieldError)
