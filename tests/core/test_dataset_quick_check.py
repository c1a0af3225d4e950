"""The two tiers of the dataset reader: the whole-array check accepts exactly what the per-field
check accepts, and a line it turns down still gets an error naming the line and the field."""

import json

import numpy as np
import pytest

from cellcal.dataset import QuickTier, _parse_sample, read_dataset
from cellcal.errors import DatasetError

HEADER = {"format": "cellcal-dataset", "version": 1, "mount": "flange",
          "sensor": {"kind": "stripe"},
          "reference": {"kind": "plane", "normal": [0, 0, 1], "offset": 0.1},
          "initial": [0.01, 0.02, 0.1, 0, 0, 0.5]}
GOOD = {"flange": [0.5, 0, 0.4, 3.14, 0, 0], "points": [[0.01, 0, 0.2], [0.02, 0, 0.21]]}


def read_lines(tmp_path, *samples_text):
    p = tmp_path / "d.jsonl"
    p.write_text("\n".join([json.dumps(HEADER), *samples_text]) + "\n")
    return read_dataset(p)


@pytest.mark.parametrize("text,field", [
    ('{"flange": [0.5, 0, 0.4, 3.14, 0, 0], "points": [[true, 0, 0.2]]}', "points[0]"),
    ('{"flange": [0.5, 0, 0.4, 3.14, 0, 0], "points": [[0.1, 0, 0.2], ["0.1", 0, 0.2]]}',
     "points[1]"),
    ('{"flange": [0.5, 0, 0.4, 3.14, 0, 0], "points": [[0.1, 0, 0.2], [0.1, 0, 1e999]]}',
     "points[1]"),
    ('{"flange": [0.5, 0, 0.4, 3.14, 0, 0], "points": [[0.1, 0, 0.2], [0.1, 0]]}', "points[1]"),
    ('{"flange": [0.5, 0, 0.4, 3.14, 0, 0], "points": [[[0.1, 0, 0.2]]]}', "points[0]"),
    ('{"flange": [0.5, 0, 0.4, 3.14, 0, 0], "points": [[0.1, 0, null]]}', "points[0]"),
    ('{"flange": [0.5, 0, 0.4, 3.14, 0, false], "points": []}', "flange"),
    ('{"flange": [0.5, 0, 0.4, 3.14, 0], "points": []}', "flange"),
    ('{"flange": [0.5, 0, 0.4, 3.14, 0, 0], "points": [], "q": null}', "q"),
    ('{"flange": [0.5, 0, 0.4, 3.14, 0, 0], "points": [], "q": [0, 0, 0, 0, 0, 1e400]}', "q"),
    ('{"flange": [0.5, 0, 0.4, 3.14, 0, 0], "points": [], "id": true}', "id"),
    ('{"flange": [0.5, 0, 0.4, 3.14, 0, 0], "points": [], "t": 5}', "t"),
    ('{"flange": [0.5, 0, 0.4, 3.14, 0, 0], "points": {"x": 1}}', "points"),
    ('{"points": []}', "flange"),
])
def test_a_bad_line_is_named_with_its_field(tmp_path, text, field):
    good = json.dumps(GOOD)
    with pytest.raises(DatasetError) as e:
        read_lines(tmp_path, good, good, text, good)
    assert (e.value.line, e.value.field) == (4, field)
    assert "d.jsonl, line 4" in str(e.value)


def test_quick_check_turns_down_what_the_exact_check_refuses():
    """Every refused line above is also refused by the quick tier (never accepted wrongly)."""
    for text in ['{"flange": [0, 0, 0, 0, 0, 0], "points": [[true, 0, 0]]}',
                 '{"flange": [0, 0, 0, 0, 0, "0"], "points": []}',
                 '{"flange": [0, 0, 0, 0, 0, 0], "points": [[0, 0, 1e999]]}',
                 '{"flange": [0, 0, 0, 0, 0, 0], "points": [[0, 0]]}',
                 '{"flange": [0, 0, 0, 0, 0, 0], "points": [[0, 0], [0, 0, 0, 0]]}',
                 '{"flange": [0, 0, 0, 0, 0, 0], "points": [[0, 0, 0], [[0], 0, 0]]}',
                 '{"flange": [[0, 0], [], 0, 0, 0, 0], "points": []}',
                 '{"flange": [0, 0, 0, 0, 0, 0], "points": [], "id": true}',
                 '[{"flange": [0, 0, 0, 0, 0, 0], "points": []}]']:
        assert QuickTier().sample(text.encode()) is None, text


def test_quick_and_exact_checks_agree_on_good_lines():
    rng = np.random.default_rng(3)
    for n in (0, 1, 5, 300):
        obj = {"flange": rng.normal(size=6).tolist(), "points": rng.normal(size=(n, 3)).tolist(),
               "q": [0, -1, 1, 2, 3, 4], "t": "2026-12-16T10:00:00Z", "id": n,
               "spread_m": 1e-6, "reads": 5}
        if n == 5:
            obj["points"] = [[1, 2, 3]] * 5          # integers are numbers too
        text = json.dumps(obj)
        quick, exact = QuickTier().sample(text.encode()), _parse_sample("f", 2, obj)
        assert quick is not None
        assert quick.points.shape == exact.points.shape == (n, 3)
        assert quick.points.dtype == exact.points.dtype == float
        assert np.array_equal(quick.points, exact.points)
        assert np.array_equal(quick.flange.as_matrix(), exact.flange.as_matrix())
        assert (quick.q, quick.t, quick.id, quick.extra) == (exact.q, exact.t, exact.id,
                                                             exact.extra)


def test_a_line_with_true_elsewhere_is_read_exactly(tmp_path):
    """``true`` in an extra field sends the line to the exact check, which accepts it."""
    line = json.dumps({**GOOD, "settled": True})
    ds = read_lines(tmp_path, line)
    assert ds.samples[0].extra == {"settled": True} and ds.samples[0].points.shape == (2, 3)


@pytest.mark.parametrize("bad", [b'{"flange": [0, 0, 0, 0, 0, 0], "points": [], "t": "\xff"}',
                                 b'\xfe{"flange": [0, 0, 0, 0, 0, 0], "points": []}'])
def test_a_line_that_is_not_utf8_is_named(tmp_path, bad):
    p = tmp_path / "d.jsonl"
    good = json.dumps(GOOD).encode()
    p.write_bytes(b"\n".join([json.dumps(HEADER).encode(), good, bad, good]) + b"\n")
    with pytest.raises(DatasetError) as e:
        read_dataset(p)
    assert e.value.line == 3 and "not UTF-8" in str(e.value)
