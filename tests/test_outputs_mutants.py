"""Training curves as masp/outputs.py writes them (docs/mutation.md): the CSV's columns and values exactly,
the figure beside it only when panels are asked for, and nothing for no records."""

from __future__ import annotations

import math

from masp.outputs import _number, write_curves

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def test_curves_are_a_csv_of_every_numeric_key_and_a_figure(tmp_path):
    rows = [
        {"step": 1, "loss": 0.5, "phase": "bc", "note": "text"},
        {"step": 2, "loss": 0.25, "phase": "ppo", "extra": 3},
    ]
    write_curves(rows, tmp_path / "curves", x="step", panels=["loss"], phase="phase")
    assert (tmp_path / "curves.csv").read_text().splitlines() == ["extra,loss,step", ",0.5,1", "3,0.25,2"]
    assert (tmp_path / "curves.png").read_bytes().startswith(PNG_MAGIC)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["curves.csv", "curves.png"]


def test_curves_keep_the_fields_named_and_draw_nothing_without_panels(tmp_path):
    rows = [{"step": 1, "loss": 0.5, "reward": 2.0}]
    write_curves(rows, tmp_path / "run" / "curves.csv", x="step", panels=[], fields=["step", "reward"])
    assert (tmp_path / "run" / "curves.csv").read_text().splitlines() == ["step,reward", "1,2.0"]
    assert sorted(p.name for p in (tmp_path / "run").iterdir()) == ["curves.csv"]


def test_no_records_write_nothing(tmp_path):
    write_curves([], tmp_path / "curves", x="step", panels=["loss"])
    assert list(tmp_path.iterdir()) == []


def test_a_records_value_reads_as_a_number_or_as_missing():
    assert _number("2.5") == 2.5 and _number(3) == 3.0 and _number(0) == 0.0
    assert math.isnan(_number(None)) and math.isnan(_number(""))


def test_many_records_are_drawn_with_their_moving_mean(tmp_path):
    rows = [{"step": k, "loss": 1.0 / (k + 1), "stage": "a" if k < 30 else "b"} for k in range(60)]
    rows[5]["loss"] = ""  # read back from a CSV: a missing value
    write_curves(rows, tmp_path / "curves", x="step", panels=["loss", "step", "loss"], phase="stage")
    assert (tmp_path / "curves.png").read_bytes().startswith(PNG_MAGIC)
