"""Bad input to the DARP reader and route checker: a one-line ValueError naming the problem."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from masp.algos.darp import check_routes, read_instance
from masp.data import data_path

A2_16 = data_path("darp/instances/a2-16.txt")


def with_line(tmp_path: Path, line: int, field: int, text: str) -> Path:
    """a2-16 with field ``field`` (0-based) of line ``line`` (1-based) replaced by ``text``."""
    lines = A2_16.read_text().splitlines()
    fields = lines[line - 1].split()
    fields[field] = text
    lines[line - 1] = " ".join(fields)
    path = tmp_path / "edited.txt"
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.mark.parametrize(
    ("line", "field", "text", "message"),
    [
        # Header ``K n T Q L``.
        (1, 4, "nan", "line 1: max_ride_time 'nan' is not finite"),
        (1, 4, "inf", "line 1: max_ride_time 'inf' is not finite"),
        (1, 4, "-30", "line 1: max_ride_time '-30' is out of range"),
        (1, 2, "nan", "line 1: max_route_duration 'nan' is not finite"),
        (1, 1, "16.5", "line 1: requests '16.5' is not an integer"),
        (1, 1, "inf", "line 1: requests 'inf' is not finite"),
        (1, 0, "2.5", "line 1: vehicles '2.5' is not an integer"),
        (1, 0, "0", "line 1: vehicles '0' is out of range"),
        (1, 3, "3.5", "line 1: capacity '3.5' is not an integer"),
        (1, 3, "nan", "line 1: capacity 'nan' is not finite"),
        # Node lines ``id x y service_time load tw_start tw_end``; line 3 is node 1, a pickup.
        (3, 0, "1.5", "line 3: id '1.5' is not an integer"),
        (3, 1, "nan", "line 3: x 'nan' is not finite"),
        (3, 2, "-inf", "line 3: y '-inf' is not finite"),
        (3, 3, "nan", "line 3: service_time 'nan' is not finite"),
        (3, 3, "-3", "line 3: service_time '-3' is out of range"),
        (3, 4, "0.5", "line 3: load '0.5' is not an integer"),
        (3, 4, "nan", "line 3: load 'nan' is not finite"),
        (3, 5, "nan", "line 3: tw_start 'nan' is not finite"),
        (3, 6, "inf", "line 3: tw_end 'inf' is not finite"),
        (3, 5, "2000", "line 3: time window [2000, 1440] closes before it opens"),
    ],
)
def test_reader_rejects_non_finite_and_non_integral_values(tmp_path, line, field, text, message):
    path = with_line(tmp_path, line, field, text)
    with pytest.raises(ValueError) as error:
        read_instance(path)
    assert str(error.value).startswith(f"{path}, {message}")
    assert "\n" not in str(error.value)


def test_reader_still_reads_an_integral_count_written_as_a_float(tmp_path):
    instance = read_instance(with_line(tmp_path, 1, 1, "16.0"))
    assert instance.n_requests == 16 and isinstance(instance.n_requests, int)


@pytest.mark.parametrize(
    ("routes", "message"),
    [
        ([1, 17], "routes must be a list of routes .* entry 0 is 1 \\(int\\); wrap a single route"),
        ("1 17", "routes must be a list of routes .* got str"),
        (None, "routes must be a list of routes .* got NoneType"),
        ([["1", "17"]], "node id '1' on vehicle 0 is a str, expected an integer"),
        ([[1, 17], [2.0, 18]], "node id 2.0 on vehicle 1 is a float, expected an integer"),
        ([[True, 17]], "node id True on vehicle 0 is a bool, expected an integer"),
        ([[None]], "node id None on vehicle 0 is a NoneType"),
    ],
)
def test_checker_rejects_malformed_routes(routes, message):
    instance = read_instance(A2_16)
    with pytest.raises(ValueError, match=message) as error:
        check_routes(instance, routes)
    assert "\n" not in str(error.value)


def test_checker_accepts_numpy_integer_ids():
    instance = read_instance(A2_16)
    optimum = json.loads(data_path("darp/optimal_routes/a2-16.json").read_text())
    as_numpy = [np.array(route, dtype=np.int64) for route in optimum["routes"]]
    assert check_routes(instance, as_numpy) == pytest.approx(optimum["obj"], abs=1e-6)


def test_missing_data_file_is_an_error():
    with pytest.raises(FileNotFoundError, match=r"masp data 'darp/no-such-file\.txt' is missing"):
        data_path("darp/no-such-file.txt")


@pytest.mark.parametrize(
    ("line", "field", "text"), [(1, 1, "1_6"), (3, 1, "1_0"), (3, 4, "+1_0"), (3, 3, "\u0661\u0660")]
)
def test_reader_refuses_what_python_reads_but_no_number_file_holds(tmp_path, line, field, text):
    path = with_line(tmp_path, line, field, text)
    with pytest.raises(ValueError) as error:
        read_instance(path)
    name = ["id", "x", "y", "service_time", "load"][field] if line > 1 else "requests"
    assert str(error.value) == f"{path}, line {line}: {name} {text!r} is not a number"


def test_an_instance_too_big_to_hold_its_distances_is_refused_before_its_nodes_are_read(tmp_path):
    requests = 10_000
    path = tmp_path / "big.txt"
    node = "0 0.0 0.0 0 0 0 1440\n"
    path.write_text(f"2 {requests} 480 6 90\n" + node * (2 * requests + 2))
    with pytest.raises(ValueError) as error:
        read_instance(path)
    assert str(error.value).startswith(f"{path} requests=10000: the distances between its 20002 nodes would take about")
