"""The learning curve's resumable file: absent means none yet; a file that is not a curve is a clear error."""

import pytest

from videoworld.errors import BadValue
from videoworld.eval.curve import earlier_curve, learning_curve


def test_an_absent_curve_is_empty(tmp_path):
    assert earlier_curve(tmp_path / "curve.json") == {}


@pytest.mark.parametrize("text", ["", "{not json", "[1, 2]"])
def test_a_file_that_is_not_a_curve_names_itself_and_is_kept(tmp_path, text):
    (tmp_path / "curve.json").write_text(text)  # e.g. `videoworld eval curve --json > RUN/curve.json`
    with pytest.raises(BadValue, match="curve.json"):
        learning_curve(tmp_path, "state", tmp_path / "testset")
    assert (tmp_path / "curve.json").read_text() == text  # nothing replaced


def test_curves_read_back_and_plot_side_by_side(tmp_path):
    from videoworld.errors import NotFound
    from videoworld.eval.curve import curve_figure, read_curve
    from videoworld.io import write_json_atomic

    with pytest.raises(NotFound, match="eval curve"):
        read_curve(tmp_path)
    rows = [{"step": s, "tokens": 100 * s, "minutes": s / 10, "action_accuracy": s / 1000, "action_accuracy_ci": [0, 0.5],
             "action_value": 0.5, "action_value_ci": [0.4, 0.6], "legal_rate_first_sample": 0.9} for s in (100, 200)]
    write_json_atomic(tmp_path / "curve.json", {"settings": {}, "rows": rows})
    assert read_curve(tmp_path) == rows
    png = curve_figure({"a": rows, "b": read_curve(tmp_path)}, tmp_path / "fig.png")
    assert png.read_bytes()[:4] == b"\x89PNG"
