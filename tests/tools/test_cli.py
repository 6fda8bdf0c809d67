"""Claims of the command line (cli.main, python -m wheelrail_env): ``simulate`` returns 0 and writes the CSV
(where ``--csv`` says), a JSON summary holding config and summary, and a real PNG; ``--no-plot`` writes no PNG;
``estimate`` reads the simulate CSV as is and writes estimate.csv, estimate.json and estimate.png and prints
the low-adhesion stretches; ``conditions`` lists every catalogue name; bad arguments return 2 with a single
"error:" line on stderr and no traceback; ``--help`` exits 0; and ``python -m wheelrail_env`` runs as a
separate process."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from wheelrail_env.physics.conditions import RAIL_CONDITIONS
from wheelrail_env.tools.cli import main

REPO_ROOT = Path(__file__).resolve().parents[2]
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
                                       ["episode", "--help"], ["estimate", "--help"]])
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


# -- estimate ------------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def estimated_run(tmp_path_factory):
    folder = tmp_path_factory.mktemp("estimated")
    signals = folder / "demo" / "c_d.csv"
    simulated = main(["simulate", "--condition", "C_D", "--seconds", "4", "--no-plot", "--out", str(folder / "demo"),
                      "--csv", str(signals)])
    return simulated, signals, folder


def test_simulate_csv_option_chooses_where_the_signals_go(estimated_run):
    status, signals, folder = estimated_run
    assert status == 0 and signals.is_file() and not (folder / "demo" / "signals.csv").exists()
    assert (folder / "demo" / "summary.json").is_file()


def test_estimate_reads_the_simulate_csv_and_writes_its_outputs(estimated_run, capsys):
    _, signals, folder = estimated_run
    out = folder / "estimate"
    assert main(["estimate", str(signals), "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "4000 samples at 1000 Hz" in printed and "low-adhesion stretches" in printed
    assert "filter 3 (C_D at 90% of peak)" in printed
    lines = (out / "estimate.csv").read_text().splitlines()
    assert lines[0].startswith("time_s,speed_m/s,design_speed_m/s,torque_Nm,residual_filter_1")
    assert len(lines) == 1 + 40  # every 0.1 s
    document = json.loads((out / "estimate.json").read_text())
    assert set(document) == {"run", "settings", "assumptions", "summary", "rows"}
    assert len(document["rows"]) == 40 and document["settings"]["sample_time_s"] == 0.001
    assert document["summary"]["low_adhesion_stretches"] and document["summary"]["speed_recorded"]
    assert (out / "estimate.png").read_bytes()[:8] == PNG_MAGIC


def test_estimate_without_speed_states_the_assumption(tmp_path, capsys):
    recording = tmp_path / "imu.csv"
    rows = [f"{k},{0.01 * (k % 7)},{0.1 * (k % 5)}" for k in range(0, 1500)]
    recording.write_text("time [ms],yaw_rate [deg/s],lateral_accel [m/s^2]\n" + "\n".join(rows) + "\n")
    assert main(["estimate", str(recording), "--out", str(tmp_path / "out"), "--speed", "25", "--every", "0",
                 "--no-plot"]) == 0
    assert "speed assumed constant at 25 m/s" in capsys.readouterr().out
    document = json.loads((tmp_path / "out" / "estimate.json").read_text())
    assert any("constant 25 m/s" in note for note in document["assumptions"])
    assert len(document["rows"]) == 1500 and not (tmp_path / "out" / "estimate.png").exists()


def _bad_recordings(folder: Path) -> dict[str, Path]:
    files = {"no-column": "time,yaw_rate\n0,1\n0.001,1\n",
             "backwards": "time,yaw_rate,ay\n0,1,1\n0.002,1,1\n0.001,1,1\n",
             "good": "time,yaw_rate,ay,speed\n" + "".join(f"{k / 1000},0,0,20\n" for k in range(50))}
    paths = {}
    for name, text in files.items():
        paths[name] = folder / f"{name}.csv"
        paths[name].write_text(text)
    (folder / "calibration.json").write_text('{"log_mean": [0, 0]}')
    return paths


@pytest.mark.parametrize("case,arguments", [
    ("missing-file", ["nothing.csv"]),
    ("no-column", ["no-column.csv"]),
    ("backwards", ["backwards.csv"]),
    ("bad-units", ["good.csv", "--units", "yaw_rate"]),
    ("unknown-unit", ["good.csv", "--units", "yaw_rate=rev/fortnight"]),
    ("speed-twice", ["good.csv", "--speed", "30"]),
    ("bad-calibration", ["good.csv", "--calibration", "calibration.json"]),
    ("bad-every", ["good.csv", "--every", "-1"]),
])
def test_bad_estimate_input_returns_2_with_one_error_line(case, arguments, tmp_path, capsys, monkeypatch):
    _bad_recordings(tmp_path)
    monkeypatch.chdir(tmp_path)
    status = main(["estimate", *arguments, "--no-plot", "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert status == 2, err
    assert err.startswith("error:") and len(err.strip().splitlines()) == 1 and "Traceback" not in err
