"""JSON and CSV text of the controller contract (``flexplan.export``, ``pipeline``): the
fast paths for whole arrays write what the element-by-element conversion writes."""

from __future__ import annotations

import json
import types

import numpy as np

from flexplan.export import dumps
from flexplan.pipeline import SETPOINT_COLUMNS, setpoint_csv


def test_arrays_are_written_as_their_elements_and_non_finite_values_as_null():
    doc = {"f": np.array([[0.1, -0.0], [1e-300, 2.5e10]]), "i": np.arange(3, dtype=np.int32),
           "b": np.array([True, False]), "nan": np.array([1.0, np.nan, -np.inf]),
           "scalars": [np.float64(0.3), np.int64(-4), np.bool_(False), float("inf")]}
    by_element = {"f": [[0.1, -0.0], [1e-300, 2.5e10]], "i": [0, 1, 2], "b": [True, False],
                  "nan": [1.0, None, None], "scalars": [0.3, -4, False, None]}
    assert dumps(doc) == json.dumps(by_element, indent=1) + "\n"
    assert dumps(doc, indent=None) == json.dumps(by_element) + "\n"
    assert type(json.loads(dumps(doc))["i"][0]) is int


def test_a_setpoint_row_is_each_value_formatted_on_its_own():
    rng = np.random.default_rng(7)
    n = 50
    stream = types.SimpleNamespace(t=np.arange(n) / 250.0, position=rng.normal(size=(n, 2, 3)),
                                   velocity=rng.normal(size=(n, 2, 3)) * 1e-3,
                                   acceleration=rng.normal(size=(n, 2, 3)))
    stream.velocity[3, 1, 2] = -0.0
    lines = setpoint_csv(stream, 1).splitlines()
    assert not lines[4].split(",")[6].startswith("-")  # -0.0 is written as 0
    assert lines[0] == ",".join(SETPOINT_COLUMNS)
    assert len(lines) == n + 1
    for k, line in enumerate(lines[1:]):
        values = [stream.t[k], *stream.position[k, 1], *stream.velocity[k, 1],
                  *stream.acceleration[k, 1]]
        fields = line.split(",")
        assert len(fields) == len(values) == len(SETPOINT_COLUMNS)
        for text, v in zip(fields, values, strict=True):
            assert float(text) == round(float(v), len(text.split(".")[1]))
