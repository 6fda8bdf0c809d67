"""Claims about the package's declared types: a program that uses wheelrail_env wrongly fails mypy where it is
wrong, and nowhere else, when the package is installed as a user gets it (in site-packages, found through its
py.typed marker); without the marker mypy would not read the package at all."""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "wheelrail_env"

#: A user's program: each line marked "wrong (code)" misuses a typed public name, the others are correct.
PROGRAM = textwrap.dedent("""\
    from wheelrail_env import FilterBank, WheelsetParams, creep_curve

    WheelsetParams(wheelset_mass=1300.0)
    WheelsetParams(wheelset_mass="heavy")  # wrong (arg-type): a mass is a float
    FilterBank(batch_size="2")  # wrong (arg-type): a batch size is an int
    peak: float = creep_curve("dry").peak_adhesion()
    label: str = creep_curve("dry").peak_adhesion()  # wrong (assignment): the peak is a float
    """)
EXPECTED = [(number, match[1]) for number, line in enumerate(PROGRAM.splitlines(), 1)
            if (match := re.search(r"# wrong \(([a-z-]+)\)", line))]


def installed_copy(root: Path, marker: bool = True) -> Path:
    """A bare virtual environment (no other packages: their names are Any to mypy) with a copy of the package
    in its site-packages, with or without py.typed; returns its interpreter."""
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(root / "env")], check=True)
    python = root / "env" / "bin" / "python"
    site = subprocess.run([str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                          check=True, capture_output=True, text=True).stdout.strip()
    copy = Path(site) / "wheelrail_env"
    shutil.copytree(PACKAGE, copy, ignore=shutil.ignore_patterns("__pycache__", "*.nbi", "*.nbc"))
    if not marker:
        (copy / "py.typed").unlink()
    return python


def mypy_errors(root: Path, python: Path) -> list[tuple[int, str]]:
    """(line, error code) of each error mypy reports in the program, checked against ``python``'s packages."""
    program = root / "program.py"
    program.write_text(PROGRAM)
    result = subprocess.run([sys.executable, "-m", "mypy", "--python-executable", str(python), "--cache-dir",
                             str(root / "cache"), "--no-error-summary", "--python-version", "3.11", program.name],
                            cwd=root, capture_output=True, text=True)
    assert result.returncode in (0, 1), result.stdout + result.stderr  # 2: mypy itself failed
    return [(int(match[1]), match[2]) for match in
            re.finditer(r"^program\.py:(\d+): error: .*\[([a-z-]+)\]$", result.stdout, re.MULTILINE)]


def test_mypy_reports_each_misuse_of_the_installed_package_and_nothing_else(tmp_path):
    assert len(EXPECTED) == 3
    assert mypy_errors(tmp_path, installed_copy(tmp_path)) == EXPECTED


def test_without_its_marker_mypy_would_not_read_the_package(tmp_path):
    errors = mypy_errors(tmp_path, installed_copy(tmp_path, marker=False))
    assert errors == [(1, "import-untyped")]
