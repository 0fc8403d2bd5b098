"""The learning curve's resumable file: absent means none yet; a file that is not a curve is a clear error."""

import pytest

from videoworld.errors import BadValue
from videoworld.eval.curve import _earlier_rows, learning_curve


def test_an_absent_curve_is_empty(tmp_path):
    assert _earlier_rows(tmp_path / "curve.json") == {}


@pytest.mark.parametrize("text", ["", "{not json", "[1, 2]"])
def test_a_file_that_is_not_a_curve_names_itself_and_is_kept(tmp_path, text):
    (tmp_path / "curve.json").write_text(text)  # e.g. `videoworld eval curve --json > RUN/curve.json`
    with pytest.raises(BadValue, match="curve.json"):
        learning_curve(tmp_path, "state", tmp_path / "testset")
    assert (tmp_path / "curve.json").read_text() == text  # nothing replaced
