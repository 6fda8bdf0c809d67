"""Claims of the command line (cli.main, python -m wheelrail_env): ``simulate`` returns 0 and writes the CSV,
a JSON summary holding config and summary, and a real PNG; ``--no-plot`` writes no PNG; ``conditions`` lists
every catalogue name; bad arguments return 2 with a single "error:" line on stderr and no traceback;
``--help`` exits 0; and ``python -m wheelrail_env`` runs as a separate process."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from wheelrail_env.cli import main
from wheelrail_env.creep import RAIL_CONDITIONS

REPO_ROOT = Path(__file__).resolve().parents[1]
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def plotted_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("plotted")
    status = main(["simulate", "--seconds", "2", "--out", str(out)])
    return status, out


def test_simulate_returns_zero(plotted_run):
    status, _ = plotted_run
    assert status == 0


def test_simulate_writes_signals_csv(plotted_run):
    _, out = plotted_run
    lines = (out / "signals.csv").read_text().splitlines()
    assert lines[0].startswith("time_s,torque_Nm,")
    assert len(lines) == 1 + 2000


def test_simulate_writes_summary_json_with_config_and_summary(plotted_run):
    _, out = plotted_run
    document = json.loads((out / "summary.json").read_text())
    assert set(document) == {"config", "summary"}
    assert document["config"]["seconds"] == 2.0
    assert "final_adhesion_used" in document["summary"]


def test_simulate_writes_a_real_png(plotted_run):
    _, out = plotted_run
    png = (out / "simulation.png").read_bytes()
    assert png[:8] == PNG_MAGIC
    assert len(png) > 1000


def test_no_plot_writes_no_png(tmp_path):
    assert main(["simulate", "--seconds", "1", "--no-plot", "--out", str(tmp_path)]) == 0
    assert (tmp_path / "signals.csv").is_file()
    assert not (tmp_path / "simulation.png").exists()


def test_conditions_prints_every_catalogue_name(capsys):
    assert main(["conditions"]) == 0
    lines = capsys.readouterr().out.splitlines()
    listed = {line.split()[0] for line in lines[1:] if line.strip()}
    assert listed == set(RAIL_CONDITIONS)


@pytest.mark.parametrize("arguments", [["--condition", "no-such-rail"], ["--seconds", "-1"], ["--speed", "0"],
                                       ["--speed", "500"]],
                         ids=["unknown-condition", "negative-seconds", "speed-0", "speed-500"])
def test_bad_argument_returns_2_with_one_error_line(arguments, tmp_path, capsys):
    status = main(["simulate", "--seconds", "0.2", "--no-plot", "--out", str(tmp_path), *arguments])
    err = capsys.readouterr().err
    assert status == 2
    assert len(err.strip().splitlines()) == 1
    assert err.startswith("error:")
    assert "Traceback" not in err


@pytest.mark.parametrize("arguments", [["--help"], ["simulate", "--help"], ["conditions", "--help"],
                                       ["episode", "--help"]])
def test_help_exits_zero(arguments, capsys):
    with pytest.raises(SystemExit) as caught:
        main(arguments)
    assert caught.value.code == 0
    assert "usage:" in capsys.readouterr().out


def test_python_dash_m_runs_a_simulation(tmp_path):
    env = {**os.environ, "PYTHONPATH": str(REPO_ROOT)}
    result = subprocess.run([sys.executable, "-m", "wheelrail_env", "simulate", "--seconds", "1", "--no-plot",
                             "--out", str(tmp_path)], cwd=REPO_ROOT, env=env, capture_output=True, text=True,
                            timeout=120)
    assert result.returncode == 0, result.stderr
    assert (tmp_path / "signals.csv").is_file()
    assert json.loads((tmp_path / "summary.json").read_text())["config"]["seconds"] == 1.0
    assert "final operating point" in result.stdout


def test_episode_writes_its_record_and_prints_a_summary(tmp_path, capsys):
    assert main(["episode", "--seconds", "2", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "20 decisions" in out and "rails:" in out
    assert (tmp_path / "episode.png").read_bytes()[:8] == PNG_MAGIC
    assert json.loads((tmp_path / "summary.json").read_text())["decisions"] == 20


def test_bad_episode_option_returns_2_with_one_error_line(tmp_path, capsys):
    assert main(["episode", "--seconds", "-2", "--no-plot", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error:") and "episode_seconds" in err and len(err.strip().splitlines()) == 1


def test_unknown_environment_id_is_refused_by_argparse(tmp_path):
    with pytest.raises(SystemExit) as caught:
        main(["episode", "--env", "WheelRail/Nothing-v0", "--out", str(tmp_path)])
    assert caught.value.code == 2
