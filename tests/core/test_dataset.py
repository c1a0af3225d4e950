"""The dataset format: read and written exactly, errors naming file, line and field."""

import json
import math

import numpy as np
import pytest

from cellcal.dataset import DatasetWriter, Header, Sample, read_dataset, write_dataset
from cellcal.errors import DatasetError
from cellcal.geometry import Pose
from cellcal.references import Plane, Sphere

HEADER = {"format": "cellcal-dataset", "version": 1, "mount": "flange",
          "sensor": {"kind": "stripe", "name": "s"},
          "reference": {"kind": "plane", "normal": [0, 0, 2], "offset": 0.1},
          "initial": [0.01, 0.02, 0.1, 0, 0, 0.5]}
SAMPLE = {"flange": [0.5, 0, 0.4, 3.14, 0, 0], "points": [[0.01, 0, 0.2], [0.02, 0, 0.21]],
          "q": [0, -1.5, 1.5, -1.5, -1.5, 0], "t": "2026-12-13T10:00:00Z", "id": 3}


def write(tmp_path, lines, newline=True):
    p = tmp_path / "d.jsonl"
    text = "\n".join(l if isinstance(l, str) else json.dumps(l) for l in lines)
    p.write_text(text + ("\n" if newline else ""))
    return p


def test_reads_header_and_samples(tmp_path):
    ds = read_dataset(write(tmp_path, [HEADER, SAMPLE, "", SAMPLE]))
    assert ds.header.mount == "flange"
    assert isinstance(ds.header.reference, Plane)
    assert np.allclose(ds.header.reference.normal, [0, 0, 1])      # normalised
    assert len(ds.samples) == 2
    assert ds.samples[0].id == 3 and ds.samples[0].points.shape == (2, 3)
    assert np.allclose(ds.samples[0].flange.as_ur(), SAMPLE["flange"])


def test_round_trip(tmp_path):
    ds = read_dataset(write(tmp_path, [HEADER, SAMPLE]))
    out = tmp_path / "out.jsonl"
    write_dataset(out, ds)
    again = read_dataset(out)
    assert again.header.to_dict() == ds.header.to_dict()
    assert again.samples[0].to_dict() == ds.samples[0].to_dict()


def field_error(tmp_path, lines, newline=True) -> DatasetError:
    with pytest.raises(DatasetError) as e:
        read_dataset(write(tmp_path, lines, newline))
    return e.value


@pytest.mark.parametrize("change,line,field", [
    ({"format": "other"}, 1, "format"),
    ({"version": 2}, 1, "version"),
    ({"mount": "wrist"}, 1, "mount"),
    ({"initial": [0, 0, 0, 0, 0]}, 1, "initial"),
    ({"sensor": {"kind": "radar"}}, 1, "sensor.kind"),
    ({"reference": {"kind": "plane", "normal": [0, 0, 1]}}, 1, "reference.offset"),
    ({"reference": {"kind": "sphere", "center": [0, 0, 0], "radius": -1}}, 1, "reference.radius"),
    ({"hold": ["everything"]}, 1, "hold"),
    ({"colour": "red"}, 1, "colour"),
])
def test_header_errors_name_line_and_field(tmp_path, change, line, field):
    err = field_error(tmp_path, [{**HEADER, **change}, SAMPLE])
    assert (err.line, err.field) == (line, field)
    assert "d.jsonl" in str(err) and f"line {line}" in str(err)


def test_higher_version_is_named(tmp_path):
    err = field_error(tmp_path, [{**HEADER, "version": 7}])
    assert "version 7" in str(err)


@pytest.mark.parametrize("change,field", [
    ({"flange": [0.5, 0, 0.4, 3.14, 0]}, "flange"),
    ({"points": [[0, 0]]}, "points[0]"),
    ({"q": [0, 0, 0]}, "q"),
    ({"points": "none"}, "points"),
    ({"flange": None}, "flange"),
])
def test_sample_errors_name_line_and_field(tmp_path, change, field):
    err = field_error(tmp_path, [HEADER, SAMPLE, {**SAMPLE, **change}])
    assert (err.line, err.field) == (3, field)


def test_nan_is_an_error(tmp_path):
    bad = json.dumps(SAMPLE).replace("0.01", "NaN", 1)
    err = field_error(tmp_path, [HEADER, bad, SAMPLE])
    assert err.line == 2 and "finite" in str(err)
    # the field is named too, as for any bad value (it had been the line alone; an audit)
    where = next(k for k, v in SAMPLE.items() if "0.01" in json.dumps(v))
    assert err.field is not None and err.field.startswith(where), err.field
    header = json.dumps(HEADER).replace('"offset": 0.1', '"offset": Infinity')
    err = field_error(tmp_path, [header, SAMPLE])
    assert (err.line, err.field) == (1, "reference.offset")
    assert "Infinity is not a finite number" in str(err)


def test_not_the_format(tmp_path):
    err = field_error(tmp_path, ["hello world"])
    assert err.line == 1 and "not a cellcal dataset" in str(err)
    with pytest.raises(DatasetError, match="empty"):
        read_dataset(write(tmp_path, [""]))


def test_cut_off_last_line_is_reported_and_skipped(tmp_path):
    cut = json.dumps(SAMPLE)[:25]
    ds = read_dataset(write(tmp_path, [HEADER, SAMPLE, cut], newline=False))
    assert len(ds.samples) == 1
    assert len(ds.warnings) == 1 and "line 3" in ds.warnings[0]


def test_garbage_in_the_middle_is_an_error(tmp_path):
    err = field_error(tmp_path, [HEADER, "{oops", SAMPLE])
    assert err.line == 2


def test_writer_appends_and_resumes(tmp_path):
    p = tmp_path / "run.jsonl"
    h = Header("cell", {"kind": "point"}, Sphere([0, 0, 0.1], 0.02, False),
               Pose.from_ur([0.5, 0, 0.5, 3.14, 0, 0]))
    w = DatasetWriter.create(p, h)
    w.append(Sample(Pose.identity(), np.array([[0, 0, 0.2]]), id=0))
    w.close()
    with open(p, "a") as f:
        f.write('{"flange": [0, 0')            # a crash mid-write
    w, ds = DatasetWriter.resume(p)
    assert len(ds.samples) == 1 and ds.warnings
    w.append(Sample(Pose.identity(), np.zeros((0, 3)), id=1))
    w.close()
    ds = read_dataset(p)
    assert [s.id for s in ds.samples] == [0, 1] and not ds.warnings
    assert ds.header.reference.radius_known is False
    assert math.isclose(ds.header.reference.radius, 0.02)
