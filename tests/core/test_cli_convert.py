"""``cellcal convert`` as a user runs it: negative numbers in any float syntax (its own ``--json``
fed back), and the impossible input it refuses (one line on stderr, exit 2) instead of turning it
into a plausible pose."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from cellcal.procedures.cli import main


def run(capsys, *argv):
    code = main(["convert", *argv])
    out = capsys.readouterr()
    return code, out.out, out.err


def refused(capsys, *argv, option):
    """Run, expect the bad-input convention (exit 2, nothing on stdout, one line on stderr
    naming the option, no traceback); the line."""
    code, out, err = run(capsys, *argv)
    assert code == 2, (out, err)
    assert out == ""
    assert err.endswith("\n") and err.count("\n") == 1, err
    assert err.startswith(f"cellcal convert: --{option}: "), err
    return err


def strict_json(text):
    """JSON as a strict parser reads it: Infinity and NaN are not JSON."""
    def no(c):
        raise AssertionError(f"{c} in the output")
    return json.loads(text, parse_constant=no)


def args(values):
    return [repr(float(v)) for v in np.ravel(values)]


def same_pose(a, b):
    return np.allclose(np.array(a["matrix"]), np.array(b["matrix"]), rtol=0, atol=1e-12)


# finding 1: negative numbers in any float syntax ----------------------------------------------

def test_negative_exponents_parse(capsys):
    code, out, err = run(capsys, "--ur", "0.1", "0.2", "0.3", "-1e-3", "0", "0", "--json")
    assert code == 0, err
    assert strict_json(out)["ur"] == [0.1, 0.2, 0.3, -0.001, 0.0, 0.0]
    code, out, err = run(capsys, "--ur", "-1E-3", "-.5e-2", "-1_0.5e-1", "-2.", "-0", "-1.2e-16",
                         "--json")
    assert code == 0, err
    assert np.allclose(strict_json(out)["ur"], [-0.001, -0.005, -1.05, -2.0, 0.0, -1.2e-16],
                       rtol=1e-12, atol=0)


def test_json_matrix_fed_back_gives_the_same_pose(capsys):
    code, out, _ = run(capsys, "--kuka", "100", "-20", "300", "180", "90", "0", "--json")
    assert code == 0
    first = strict_json(out)
    fed = args(first["matrix"])
    assert any(s.startswith("-") and "e-" in s for s in fed)   # e.g. -1.2246467991473532e-16
    code, out, err = run(capsys, "--matrix", *fed, "--json")
    assert code == 0, err
    again = strict_json(out)
    assert same_pose(first, again)
    assert np.allclose(again["kuka"], first["kuka"], rtol=0, atol=1e-9)


@pytest.mark.parametrize("option", ["ur", "kuka", "abb", "rpy", "matrix"])
def test_every_convention_of_the_json_fed_back(capsys, option):
    # a pose whose every convention has negative numbers; the UR one a -1.2e-16 component
    code, out, _ = run(capsys, "--ur", "-0.25", "0.125", "-0.5", "-1.2e-16", "-2.5", "1e-3",
                       "--json")
    assert code == 0
    d = strict_json(out)
    given = {"ur": d["ur"], "kuka": d["kuka"], "abb": d["abb"]["trans_mm"] + d["abb"]["rot"],
             "rpy": d["ur"][:3] + d["rpy_deg"], "matrix": d["matrix"]}[option]
    code, out, err = run(capsys, f"--{option}", *args(given), "--json")
    assert code == 0, err
    assert same_pose(d, strict_json(out))


def test_installed_program_takes_negative_exponents():
    exe = Path(sys.executable).parent / "cellcal"
    out = subprocess.run([str(exe), "convert", "--matrix", "-1", "-1.2246467991473532e-16", "0",
                          "0.1", "1.2246467991473532e-16", "-1", "0", "0.2", "0", "0", "1", "0.3",
                          "0", "0", "0", "1", "--json"], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert np.allclose(json.loads(out.stdout)["ur"], [0.1, 0.2, 0.3, 0, 0, np.pi])


def test_other_commands_parse_as_before():
    # only convert's parser takes "-1e-3" for a number: plan's --margin still wants a value
    with pytest.raises(SystemExit) as e:
        main(["plan", "--config", "cell.yaml", "--margin", "-1e-3"])
    assert e.value.code == 2


# finding 2: impossible input refused -----------------------------------------------------------

def test_non_finite_numbers_refused(capsys):
    assert "finite" in refused(capsys, "--ur", "0.1", "0.2", "0.3", "-inf", "0", "0",
                               option="ur")
    assert "finite" in refused(capsys, "--rpy", "0.1", "0.2", "0.3", "-nan", "0", "0",
                               option="rpy")
    assert "finite" in refused(capsys, "--kuka", "0", "0", "-1e400", "0", "0", "0",
                               option="kuka")


def test_overflow_is_never_printed(capsys):
    err = refused(capsys, "--ur", "0.1", "0.2", "1e308", "0", "0", "0", "--json", option="ur")
    assert "millimetres given?" in err
    # a quaternion of finite numbers whose length overflows is still a rotation, quietly
    code, out, err = run(capsys, "--abb", "0", "0", "0", "1e308", "1e308", "0", "0", "--json")
    assert code == 0 and err == ""
    assert np.allclose(strict_json(out)["ur"], [0, 0, 0, np.pi / 2, 0, 0])


def test_a_value_that_would_print_as_inf_is_refused(capsys, monkeypatch):
    # the last guard: whatever a conversion gives, no inf or nan reaches stdout
    from cellcal.geometry import Pose

    monkeypatch.setattr(Pose, "as_abb", lambda self: (np.array([np.inf, 0, 0]),
                                                      np.array([1.0, 0, 0, 0])))
    for table in ([], ["--json"]):
        err = refused(capsys, "--kuka", "100", "0", "0", "0", "0", "0", *table, option="kuka")
        assert "inf or nan" in err


@pytest.mark.parametrize("matrix, says", [
    ([1, 0.5, 0, 0.1, 0, 1, 0, 0.2, 0, 0, 1, 0.3, 0, 0, 0, 1], "differs from I by 0.5"),
    ([2, 0, 0, 0, 0, 2, 0, 0, 0, 0, 2, 0, 0, 0, 0, 1], "differs from I by 3"),
    ([1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1.001, 0, 0, 0, 0, 1], "sheared or scaled"),
])
def test_sheared_or_scaled_matrix_refused(capsys, matrix, says):
    err = refused(capsys, "--matrix", *map(str, matrix), option="matrix")
    assert "the rotation part is not a rotation" in err and says in err


def test_matrix_bottom_row_must_be_0001(capsys):
    err = refused(capsys, "--matrix", *map(str, [1, 0, 0, 0.1, 0, 1, 0, 0.2, 0, 0, 1, 0.3,
                                                  0, 0, 0.5, 1]), option="matrix")
    assert "bottom row is 0 0 0.5 1, not 0 0 0 1" in err
    # the matrix given column by column: the translation in the bottom row
    err = refused(capsys, "--matrix", *map(str, [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0,
                                                  0.1, 0.2, 0.3, 1]), option="matrix")
    assert "not 0 0 0 1" in err and "transposed" in err


def test_matrix_reflection_still_refused(capsys):
    err = refused(capsys, "--matrix", *map(str, [-1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0,
                                                  0, 0, 0, 1]), option="matrix")
    assert "reflection" in err


def test_matrix_printed_with_six_decimals_is_taken(capsys):
    # rounding to 6 decimals leaves R^T R off I by up to ~1.7e-6: such a matrix is a rotation
    code, out, _ = run(capsys, "--ur", "0.1", "-0.2", "0.3", "1.1", "-2.2", "0.7", "--json")
    d = strict_json(out)
    rounded = [f"{v:.6f}" for v in np.ravel(d["matrix"])]
    code, out, err = run(capsys, "--matrix", *rounded, "--json")
    assert code == 0, err
    assert np.allclose(strict_json(out)["ur"], d["ur"], atol=1e-5)


def test_degrees_for_radians_refused(capsys):
    err = refused(capsys, "--ur", "0.1", "0.2", "0.3", "0", "0", "90", option="ur")
    assert "degrees given? a UR rotation vector is in radians" in err
    assert "90" in err
    # up to 2 pi is a rotation vector in radians (one turn of -6.2 rad is -0.083 rad)
    code, out, _ = run(capsys, "--ur", "0.1", "0.2", "0.3", "0", "0", "-6.2", "--json")
    assert code == 0
    assert np.isclose(strict_json(out)["ur"][5], 2 * np.pi - 6.2)
    # KUKA, RPY angles are in degrees: 90 is a quarter turn
    code, out, _ = run(capsys, "--rpy", "0.1", "0.2", "0.3", "0", "0", "90", "--json")
    assert code == 0 and np.isclose(strict_json(out)["ur"][5], np.pi / 2)


@pytest.mark.parametrize("option, values", [
    ("ur", ["100", "200", "300", "0", "0", "0"]),
    ("rpy", ["100", "200", "300", "0", "0", "0"]),
    ("matrix", ["1", "0", "0", "100", "0", "1", "0", "200", "0", "0", "1", "300",
                "0", "0", "0", "1"]),
])
def test_millimetres_for_metres_refused(capsys, option, values):
    err = refused(capsys, f"--{option}", *values, option=option)
    assert "millimetres given? positions are in metres" in err
    assert "374.166 m" in err


def test_millimetre_options_take_millimetres(capsys):
    code, out, _ = run(capsys, "--kuka", "100", "200", "300", "0", "0", "0", "--json")
    assert code == 0 and np.allclose(strict_json(out)["ur"], [0.1, 0.2, 0.3, 0, 0, 0])
    code, out, _ = run(capsys, "--abb", "100", "200", "300", "1", "0", "0", "0", "--json")
    assert code == 0 and np.allclose(strict_json(out)["ur"], [0.1, 0.2, 0.3, 0, 0, 0])
    # a cell's size in metres is taken
    code, out, _ = run(capsys, "--ur", "9.9", "0", "0", "0", "0", "0", "--json")
    assert code == 0


def test_wrong_count_keeps_argparse_convention(capsys):
    with pytest.raises(SystemExit) as e:
        main(["convert", "--ur", "1", "2"])
    assert e.value.code == 2
    assert "expected 6 arguments" in capsys.readouterr().err


# ordinary input: the same output as before -----------------------------------------------------

BEFORE = {  # the output of the code before these checks (commit 56bc3e0)
    ("--ur", "0.1", "0.2", "0.3", "0", "0", "3.141592653589793",):
        '{"ur": [0.1, 0.2, 0.3, 0.0, 0.0, 3.141592653589793], "matrix": [[-1.0, '
        '-1.2246467991473532e-16, 0.0, 0.1], [1.2246467991473532e-16, -1.0, 0.0, 0.2], [0.0, 0.0,'
        ' 1.0, 0.3], [0.0, 0.0, 0.0, 1.0]], "kuka": [100.0, 200.0, 300.0, 180.0, -0.0, 0.0], '
        '"abb": {"trans_mm": [100.0, 200.0, 300.0], "rot": [6.123233995736766e-17, 0.0, 0.0, '
        '1.0]}, "rpy_deg": [0.0, -0.0, 180.0]}',
    ("--ur", "0.012", "-0.034", "0.056", "0.1", "-0.2", "0.3",):
        '{"ur": [0.012, -0.034, 0.056, 0.1, -0.2, 0.3], "matrix": [[0.9357548032779188, '
        '-0.3029327134026371, -0.18054007669439773, 0.012], [0.28316496056507373, '
        '0.9505806179060914, -0.12733457491763028, -0.034], [0.21019170595074285, '
        '0.06803131640494, 0.9752903089530457, 0.056], [0.0, 0.0, 0.0, 1.0]], "kuka": [12.0, '
        '-34.0, 56.0, 16.83612679209341, -12.133586936097672, 3.9902002298573356], "abb": '
        '{"trans_mm": [12.0, -34.0, 56.0], "rot": [0.982550982155259, 0.04970884332485949, '
        '-0.09941768664971898, 0.14912652997457845]}, "rpy_deg": [3.9902002298573356, '
        '-12.133586936097672, 16.83612679209341]}',
    ("--kuka", "-512.5", "30", "-7", "-170", "45", "-12",):
        '{"ur": [-0.5125, 0.03, -0.007, 1.0833412002869234, 0.3780644069763628, '
        '-2.6646088266356025], "matrix": [[-0.696364240320019, 0.3146358149866651, '
        '-0.6450435246796916, -0.5125], [-0.1227878039689728, -0.9377583208579529, '
        '-0.3248576409108301, 0.03], [-0.7071067811865475, -0.14701576646519848, '
        '0.6916548014802256, -0.007], [0.0, 0.0, 0.0, 1.0]], "kuka": [-512.5, 30.0, -7.0, -170.0,'
        ' 45.0, -12.0], "abb": {"trans_mm": [-512.5, 30.0, -7.0], "rot": [0.11992939621111846, '
        '0.37072202492491196, 0.1293745705131427, -0.9118356982837145]}, "rpy_deg": [-12.0, 45.0,'
        ' -170.0]}',
    ("--abb", "100", "0", "50", "0.7071068", "0", "0.7071068", "0",):
        '{"ur": [0.1, 0.0, 0.05, 0.0, 1.5707963267948968, 0.0], "matrix": '
        '[[-2.220446049250313e-16, 0.0, 1.0000000000000002, 0.1], [0.0, 1.0, 0.0, 0.0], '
        '[-1.0000000000000002, 0.0, -2.220446049250313e-16, 0.05], [0.0, 0.0, 0.0, 1.0]], "kuka":'
        ' [100.0, 0.0, 50.0, -0.0, 89.99999999999999, 0.0], "abb": {"trans_mm": [100.0, 0.0, '
        '50.0], "rot": [0.7071067811865476, 0.0, 0.7071067811865476, 0.0]}, "rpy_deg": [0.0, '
        '89.99999999999999, -0.0]}',
    ("--matrix", "0", "-1", "0", "0.1", "1", "0", "0", "0.2", "0", "0", "1", "0.3", "0", "0",
     "0", "1"):
        '{"ur": [0.1, 0.2, 0.3, 0.0, 0.0, 1.5707963267948963], "matrix": [[0.0, -1.0, 0.0, 0.1], '
        '[1.0, 0.0, 0.0, 0.2], [0.0, 0.0, 1.0, 0.3], [0.0, 0.0, 0.0, 1.0]], "kuka": [100.0, '
        '200.0, 300.0, 90.0, -0.0, 0.0], "abb": {"trans_mm": [100.0, 200.0, 300.0], "rot": '
        '[0.7071067811865475, 0.0, 0.0, 0.7071067811865475]}, "rpy_deg": [0.0, -0.0, 90.0]}',
    ("--rpy", "0.5", "-0.25", "1.5", "10", "-20", "30",):
        '{"ur": [0.5, -0.25, 1.5, 0.2602604285892844, -0.29531804657711536, 0.5473805958112181], '
        '"matrix": [[0.8137976813493738, -0.5438381424823255, -0.20487412870286215, 0.5], '
        '[0.46984631039295416, 0.823172944645501, -0.3187957775971678, -0.25], '
        '[0.3420201433256687, 0.16317591116653482, 0.9254165783983234, 1.5], [0.0, 0.0, 0.0, '
        '1.0]], "kuka": [500.0, -250.0, 1500.0, 29.999999999999996, -20.0, 10.0], "abb": '
        '{"trans_mm": [500.0, -250.0, 1500.0], "rot": [0.943714364147489, 0.12767944069578063, '
        '-0.14487812541736914, 0.2685358227515692]}, "rpy_deg": [10.0, -20.0, '
        '29.999999999999996]}',
}


def _flat(d):
    return np.array([*d["ur"], *np.ravel(d["matrix"]), *d["kuka"], *d["abb"]["trans_mm"],
                     *d["abb"]["rot"], *d["rpy_deg"]])


@pytest.mark.parametrize("argv", list(BEFORE))
def test_valid_json_output_unchanged(capsys, argv):
    code, out, err = run(capsys, *argv, "--json")
    assert code == 0 and err == ""
    assert np.allclose(_flat(strict_json(out)), _flat(json.loads(BEFORE[argv])), rtol=0,
                       atol=1e-12)


def test_valid_table_output_unchanged(capsys, monkeypatch):
    monkeypatch.setenv("COLUMNS", "200")
    code, out, err = run(capsys, "--ur", "0.1", "0.2", "0.3", "0", "0", "3.141592653589793")
    assert code == 0 and err == ""
    # the value column (the conventions' names are the formatter's business)
    values = [" ".join(line.split("│")[2].split()) for line in out.splitlines() if "│" in line]
    assert values == [
        "[0.100000, 0.200000, 0.300000, 0.000000, 0.000000, 3.141593]",
        "X 100.000 mm, Y 200.000 mm, Z 300.000 mm, RX 0.0000 deg, RY 0.0000 deg, RZ 180.0000 deg "
        "(rotation vector, pendant unit set to degrees)",
        "100.000 200.000 300.000 | 180.0000 -0.0000 0.0000",
        "0.0000 -0.0000 180.0000",
        "100.000 200.000 300.000 | 0.000000 0.000000 0.000000 1.000000",
    ]


def test_the_abb_row_names_its_quaternion_order(capsys):
    """rich read "[q1..q4]" as markup and dropped it: the row said "rot" and no order."""
    assert main(["convert", "--ur", "0.1", "0.2", "0.3", "0", "0", "0"]) == 0
    assert "ABB trans (mm), rot [q1..q4]" in capsys.readouterr().out


@pytest.mark.parametrize("option, values", [
    ("kuka", ["1e6", "0", "0", "0", "0", "0"]),
    ("abb", ["0", "0", "-1e300", "1", "0", "0", "0"]),
])
def test_millimetre_positions_beyond_any_reach_refused(capsys, option, values):
    # a 1000 km (or 1e297 m) tool frame had been printed in every convention with exit 0
    err = refused(capsys, f"--{option}", *values, option=option)
    assert "beyond any robot's reach, more than 10000 mm" in err
    assert "positions are in millimetres" in err
