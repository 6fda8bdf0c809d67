"""Claims of _files.py (issue #14 item 7): every JSON input of the package (curve files, calibrations) is read
as a regular file, and hostile JSON (deep nesting, huge integers, NaN constants, a FIFO with no writer, a
folder) gets one typed error naming the file, never a traceback, a hang or a RecursionError."""

import os
import subprocess
import sys

import pytest

from wheelrail_env._files import MAX_JSON_DEPTH, parse_json, read_json
from wheelrail_env.errors import CalibrationError, CurveFileError
from wheelrail_env.physics.curve_file import load_curves
from wheelrail_env.recorded.calibration import load_calibration

HOSTILE = {
    "deep": "[" * 100_000 + "]" * 100_000,
    "huge-integer": '{"log_mean": [' + "9" * 5000 + '], "log_std": [1]}',
    "nan": '{"log_mean": [NaN], "log_std": [1]}',
    "infinity": '[{"name": "x", "creep": [0, 1], "adhesion": [0, Infinity]}]',
}


@pytest.mark.parametrize("name", sorted(HOSTILE))
@pytest.mark.parametrize("loader, error", [(load_curves, CurveFileError), (load_calibration, CalibrationError)])
def test_hostile_json_gets_one_typed_error_naming_the_file(tmp_path, name, loader, error):
    path = tmp_path / f"{name}.json"
    path.write_text(HOSTILE[name])
    with pytest.raises(error, match=str(path).replace(".", r"\.")):
        loader(path)


def test_the_depth_limit_is_what_the_error_says():
    assert parse_json("[" * MAX_JSON_DEPTH + "]" * MAX_JSON_DEPTH, ValueError, "x", "file") is not None
    with pytest.raises(ValueError, match="nests"):
        parse_json("[" * (MAX_JSON_DEPTH + 1) + "]" * (MAX_JSON_DEPTH + 1), ValueError, "x", "file")


def test_brackets_inside_strings_do_not_count_as_nesting():
    assert parse_json('["' + "[" * 1000 + '"]', ValueError, "x", "file") == ["[" * 1000]


def test_a_fifo_without_a_writer_is_refused_at_once(tmp_path):
    fifo = tmp_path / "curves.json"
    os.mkfifo(fifo)
    code = ("import sys; from wheelrail_env.physics.curve_file import load_curves\n"
            "try:\n    load_curves(sys.argv[1])\nexcept ValueError as e:\n    print(e)")
    result = subprocess.run([sys.executable, "-c", code, str(fifo)], capture_output=True, text=True, timeout=60)
    assert "FIFO" in result.stdout


def test_a_folder_is_not_a_json_file(tmp_path):
    with pytest.raises(CurveFileError, match="folder"):
        read_json(tmp_path, CurveFileError, "curve file")
