"""Claims of paper.py and ``python -m wheelrail_env paper``: the nonlinear plant seen by the four-filter bank
gives the paper's qualitative result (filter 1 best at C_A's saturation, filter 2 at C_C's, filter 3 at the
lowest adhesion, filter 4 in C_A's linear region); the outputs have the documented schema; runs are seeded."""

import dataclasses
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import wheelrail_env.tools.paper as paper
from wheelrail_env.errors import ParameterError
from wheelrail_env.physics.conditions import PAPER_CURVES, creep_curve
from wheelrail_env.physics.params import WheelsetParams
from wheelrail_env.physics.sensors import SensorSpec
from wheelrail_env.tools.cli import main
from wheelrail_env.tools.paper import FIGURE_RUNS, PaperConfig, reproduce, table1_markdown, write_outputs

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
# Shorter than the published defaults (12 s, 3 repeats) to keep CI quick; the pattern holds on every seed tried.
QUICK = PaperConfig(seconds=8.0, repeats=1, seed=5)


@pytest.fixture(scope="module")
def result():
    return reproduce(QUICK)


def test_filter1_is_best_at_the_saturation_region_of_c_a(result):
    assert result.best_filter("C_A_saturation") == 1


def test_filter2_is_best_at_the_saturation_region_of_c_c(result):
    assert result.best_filter("C_C_saturation") == 2


def test_filter3_is_best_at_the_lowest_adhesion(result):
    assert result.best_filter("C_H") == 3


def test_filter3_is_best_at_its_design_curve_c_d(result):
    assert result.best_filter("C_D_saturation") == 3


def test_filter4_is_best_in_the_linear_region_of_c_a(result):
    assert result.best_filter("C_A_linear") == 4


def test_matched_residual_grows_as_adhesion_falls(result):
    # the saturation-region motion shrinks with the adhesion, so even the best filter's residual rises
    best = [min(result.table1[name]) for name in ("C_A", "C_C", "C_H")]
    assert best[0] < best[1] < best[2]


def test_figure_runs_are_table_runs(result):
    assert result.figures["C_A_saturation"] == result.table1["C_A"]
    assert result.figures["C_D_saturation"] == result.table1["C_D"]


def test_same_seed_gives_the_same_table(result):
    assert reproduce(QUICK).table1 == result.table1


def test_another_seed_gives_another_table(result):
    other = reproduce(PaperConfig(seconds=8.0, repeats=1, seed=6))
    assert other.table1 != result.table1


def test_markdown_table_prints_ours_beside_the_papers(result):
    lines = table1_markdown(result).splitlines()
    assert len(lines) == 2 + len(PAPER_CURVES)
    assert lines[2].startswith("| C_A | 0.40 |") and lines[2].endswith("| 0.08 / 0.2 / 0.95 / 0.2-0.3 |")


def test_outputs_have_the_documented_schema(result, tmp_path):
    write_outputs(result, tmp_path)
    table = json.loads((tmp_path / "table1.json").read_text())
    assert list(table) == list(PAPER_CURVES)
    assert all(len(values) == 4 and all(isinstance(v, float) for v in values) for values in table.values())
    figures = json.loads((tmp_path / "figures.json").read_text())
    assert list(figures) == ["C_A_saturation", "C_C_saturation", "C_D_saturation", "C_A_linear"]
    assert all(len(values) == 4 for values in figures.values())
    for _, _, _, number in FIGURE_RUNS:
        (figure,) = tmp_path.glob(f"fig{number}_*.png")
        assert figure.read_bytes().startswith(PNG_MAGIC)
    assert json.loads((tmp_path / "table1_filter3_C_H.json").read_text()).keys() == table.keys()


def test_histories_cover_the_whole_run(result):
    history = result.histories["C_C_saturation"]
    assert history.shape == (len(result.time), 4) and np.all(np.isfinite(history))


@pytest.mark.parametrize("options", [{"seed": -1}, {"repeats": 0}, {"settle_seconds": 20.0},
                                     {"saturation_ratio": 1.0}, {"ramp_seconds": 5.0}])
def test_impossible_config_is_refused(options):
    with pytest.raises(ParameterError):
        PaperConfig(**options)


def test_command_writes_table_and_figures(tmp_path, capsys):
    status = main(["paper", "--out", str(tmp_path), "--seed", "2", "--seconds", "6", "--repeats", "1",
                   "--no-plot"])
    assert status == 0
    assert json.loads((tmp_path / "table1.json").read_text()).keys() == set(PAPER_CURVES)
    assert json.loads((tmp_path / "summary.json").read_text())["config"]["seed"] == 2
    assert "| C_H |" in capsys.readouterr().out
    assert not list(tmp_path.glob("*.png"))


def test_command_refuses_an_unknown_filter3_curve(tmp_path, capsys):
    assert main(["paper", "--out", str(tmp_path), "--filter3", "C_Z"]) == 2
    assert capsys.readouterr().err.startswith("error: unknown rail condition 'C_Z'")


def test_evaluate_paper_option_runs_the_reproduction(tmp_path):
    root = Path(__file__).resolve().parents[2]
    completed = subprocess.run([sys.executable, str(root / "evaluate.py"), "--paper", "--out", str(tmp_path),
                                "--seconds", "6", "--repeats", "1", "--no-plot"], capture_output=True, text=True,
                               cwd=root, timeout=300)
    assert completed.returncode == 0, completed.stderr
    assert json.loads((tmp_path / "table1.json").read_text()).keys() == set(PAPER_CURVES)


def test_figures_are_the_settled_means_of_the_histories(result):
    start = int(round(QUICK.settle_seconds / QUICK.time_step))
    for key, values in result.figures.items():
        np.testing.assert_allclose(values, result.histories[key][start:].mean(axis=0), rtol=1e-12)


def test_table1_averages_each_curve_over_its_repeats(monkeypatch):
    captured = []

    class Recording(paper.FilterBank):
        def run(self, measurements, keep_states=False):
            output = super().run(measurements, keep_states)
            captured.append(output.residuals)
            return output

    monkeypatch.setattr(paper, "FilterBank", Recording)
    config = PaperConfig(seconds=3.0, settle_seconds=2.0, repeats=2, seed=1)
    result = reproduce(config)
    settled = captured[0][int(round(config.settle_seconds / config.time_step)):].mean(axis=0)  # (runs, F)
    # runs are repeat-major; the bank's filters are 1-4 and then the other choice of filter 3
    per_curve = settled.reshape(config.repeats, len(PAPER_CURVES) + 1, 5)
    for i, name in enumerate(PAPER_CURVES):
        np.testing.assert_allclose(result.table1[name], per_curve[:, i, :4].mean(axis=0), rtol=1e-12)
        np.testing.assert_allclose(result.alternative_table1[name], per_curve[:, i, [0, 1, 4, 3]].mean(axis=0),
                                   rtol=1e-12)


def test_each_run_gets_its_own_sensor_noise(monkeypatch):
    # the same track for both runs, so that only the sensor noise can tell them apart
    original = paper.synthesise
    monkeypatch.setattr(paper, "synthesise", lambda spectrum, length, rng, name: original(
        spectrum, length=length, rng=np.random.default_rng(0), name=name))
    config = PaperConfig(seconds=1.0, settle_seconds=0.5, ramp_seconds=0.2)
    curve = creep_curve("C_A")
    measured = paper.simulate_measurements(config, [curve, curve], [0.5, 0.5], WheelsetParams(speed=config.speed))
    std = SensorSpec().sample_std(config.time_step)
    # same motion, independent noise: the difference is the noise of two sensors
    np.testing.assert_allclose(np.std(measured[:, 0] - measured[:, 1], axis=0),
                               np.sqrt(2.0) * np.array([std["yaw_rate"], std["lateral_accel"]]), rtol=0.1)


@pytest.mark.parametrize("hold_speed", [False, True])
def test_only_hold_speed_makes_the_vehicle_immovable(monkeypatch, hold_speed):
    masses = []

    def spy(config, curves, ratios, params):
        masses.append(params.vehicle_mass)
        raise RuntimeError("stop")

    monkeypatch.setattr(paper, "simulate_measurements", spy)
    with pytest.raises(RuntimeError, match="stop"):
        reproduce(PaperConfig(hold_speed=hold_speed))
    assert masses == [paper.HELD_SPEED_VEHICLE_MASS if hold_speed else WheelsetParams().vehicle_mass]


def test_alternative_table_is_the_bank_with_the_other_filter3(result):
    other = reproduce(dataclasses.replace(QUICK, filter3="C_H"))
    for name in PAPER_CURVES:
        assert result.alternative_table1[name] == pytest.approx(other.table1[name], rel=1e-12)
        assert result.alternative_table1[name][2] != pytest.approx(result.table1[name][2], rel=1e-6)
