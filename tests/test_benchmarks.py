"""Claims about the benchmark scripts that a test can check quickly: they run and write what they say. Their
figures are measurements, printed and documented, never asserted."""

import importlib.util
import json
import sys
from pathlib import Path

import numpy as np
import pytest

from wheelrail_env.envs.config import make_config
from wheelrail_env.physics.curve_generator import TRAINING_DISTRIBUTION

ROOT = Path(__file__).resolve().parents[1]


def load_script(name):
    """The script benchmarks/<name>.py as a module (the folder is not a package)."""
    module_name = f"benchmark_{name}"
    if module_name not in sys.modules:
        spec = importlib.util.spec_from_file_location(module_name, ROOT / "benchmarks" / f"{name}.py")
        module = importlib.util.module_from_spec(spec)
        sys.modules[module_name] = module  # dataclasses look their module up while the script runs
        spec.loader.exec_module(module)
    return sys.modules[module_name]


def test_robustness_writes_every_agent_under_every_perturbation(tmp_path, capsys):
    robustness = load_script("robustness")
    out = tmp_path / "robustness"
    assert robustness.main(["--quick", "--episodes", "2", "--seconds", "2", "--out", str(out)]) == 0
    assert {p.name for p in out.iterdir()} >= {"robustness.json", "robustness.md", "robustness.png"}
    report = json.loads((out / "robustness.json").read_text())
    agents = set(robustness.estimation_agents(ROOT / "models"))
    assert agents >= {"threshold", "classifier", "ppo", "dqn"}
    assert [p["name"] for p in report["perturbations"]] == list(robustness.QUICK)
    for name in robustness.QUICK:
        assert set(report["results"][name]) == agents
        assert set(report["degradation"][name]) == agents
    assert all(change["accuracy"] == 0.0 for change in report["degradation"]["nominal"].values()
               if change["accuracy"] is not None)
    assert "| perturbation |" in capsys.readouterr().out


def test_robustness_table_names_each_perturbation_once():
    robustness = load_script("robustness")
    names = [p.name for p in robustness.perturbations(30.0)]
    assert len(names) == len(set(names)) == 26 and set(robustness.QUICK) <= set(names)
    for perturbation in robustness.perturbations(30.0):
        config = robustness.make_config(split="heldout", **perturbation.options)  # every entry is a valid config
        assert config.filter_params == robustness.NOMINAL_PARAMS  # the filters keep the nominal design


# ---------------------------------------------------------------------------------------------------------
# The speed scripts: each runs (--quick), prints the machine line and a markdown table whose rows carry a
# ratio against a reference run in the same process. The figures themselves are never asserted.
# ---------------------------------------------------------------------------------------------------------
def speed_table(text, which=0):
    """The rows of markdown table number ``which`` in ``text`` as {column: cell} dicts (header and separator
    dropped); tables are runs of consecutive lines starting with "|"."""
    tables: list[list[str]] = []
    previous = False
    for line in text.splitlines():
        if line.startswith("|"):
            if not previous:
                tables.append([])
            tables[-1].append(line)
        previous = line.startswith("|")
    lines = tables[which]
    header = [cell.strip() for cell in lines[0].strip("|").split("|")]
    assert set(lines[1].replace("|", "")) == {"-"}
    return [dict(zip(header, (cell.strip() for cell in line.strip("|").split("|")))) for line in lines[2:]]


def ratio_of(cell):
    """The number in a ratio cell such as "1,234x" or "0.126x"."""
    assert cell.endswith("x"), cell
    return float(cell[:-1].replace(",", ""))


def check_speed_output(text, ratio_column, rows):
    machine = [line for line in text.splitlines() if line.startswith("machine: ")]
    assert len(machine) == 1 and " cores" in machine[0]
    table = speed_table(text)
    assert len(table) == rows
    for row in table:
        assert ratio_of(row[ratio_column]) > 0  # a figure, whatever it is
        assert row["reference, same process"]
    return table


def test_bench_plant_quick_prints_ratios_against_its_references(capsys):
    bench_plant = load_script("bench_plant")
    assert bench_plant.main(["--quick"]) == 0
    table = check_speed_output(capsys.readouterr().out, "ratio", 3 + len(bench_plant.BATCH_CASES))
    assert [row["case"].startswith("one wheelset") for row in table] == [True] * 3 + [False] * 4
    assert all("real time" in row["ours (absolute, this machine)"] for row in table[:3])
    assert all("wheelset-s per s" in row["ours (absolute, this machine)"] for row in table[3:])


def test_bench_plant_references_integrate_the_plants_equations():
    """The references compute what the plant computes: numpy_rates is state_derivative, row by row, and the
    references' final states agree with the plant's (so the ratios compare like with like)."""
    from wheelrail_env import WheelsetParams, creep_curve
    from wheelrail_env.physics.plant import state_derivative, steady_traction_state

    bench_plant = load_script("bench_plant")
    rng = np.random.default_rng(0)
    for condition, speed in (("C_A", 20.0), ("polach-dry", 12.0)):
        params = WheelsetParams(speed=speed)
        curve = creep_curve(condition)
        base = steady_traction_state(params, curve, 2000.0)
        states = base + rng.normal(scale=1e-3, size=(5, base.size)) * np.maximum(np.abs(base), 1e-3)
        torques, track = rng.uniform(0, 5000, 5), rng.normal(scale=2e-3, size=5)
        ours = bench_plant.numpy_rates(states, np.stack([params.as_array()] * 5), curve.family, curve.coefficients(),
                                       torques, track)
        expected = np.stack([state_derivative(s, params, curve, q, t) for s, q, t in zip(states, torques, track)])
        np.testing.assert_allclose(ours, expected, rtol=1e-9, atol=1e-12 * np.abs(expected).max())
    plant, torque = bench_plant.make_plant(1, "C_A", 20.0)
    assert max(bench_plant.agreement(plant, torque, 0.05).values()) < 1e-2
    plant, torque = bench_plant.make_plant(3, "C_A", 5.0)  # substeps, a batch
    assert bench_plant.agreement(plant, torque, 0.05)["numpy"] < 1e-8


def test_bench_filter_bank_quick_prints_ratios_against_filterpy(capsys):
    bench_filter_bank = load_script("bench_filter_bank")
    assert bench_filter_bank.main(["--quick"]) == 0
    table = check_speed_output(capsys.readouterr().out, "ratio", 7)
    assert all("filterpy" in row["reference, same process"] for row in table)


def test_bench_env_quick_prints_ratios_against_gymnasium(capsys):
    bench_env = load_script("bench_env")
    assert bench_env.main(["--quick", "--ids", "WheelRail/AdhesionEstimation-v0"]) == 0
    out = capsys.readouterr().out
    table = check_speed_output(out, "ratio (ours / reference)", 4)
    references = [row["reference, same process"] for row in table]
    assert "Pendulum-v1" in references[0] and "CartPole-v1" in references[1]
    assert "SyncVectorEnv` of 16 `Pendulum-v1" in references[2] and "native speed-up" in references[3]
    assert "simulated s per wall s" in out
    models = speed_table(out, 1)  # issue #15: the realistic model's step cost beside the paper model's
    assert [row["form"] for row in models] == ["one env", "native vector of 16"]
    for row in models:
        paper, realistic = (float(row[f"{m} model, steps/s"].replace(",", "")) for m in ("paper", "realistic"))
        assert ratio_of(row["step cost, realistic / paper"]) == pytest.approx(paper / realistic, rel=0.01)


def test_bench_sweep_quick_prints_the_speed_up_and_the_worker_start(capsys):
    pytest.importorskip("ray", reason="bench_sweep.py needs ray, from the ray extra: pip install 'wheelrail[ray]'")
    bench_sweep = load_script("bench_sweep")
    assert bench_sweep.main(["--quick"]) == 0
    out = capsys.readouterr().out
    rows = speed_table(out[out.index("\nsweep of "):])  # after Tune's own progress output
    assert [row["sweep"].split(" (")[0] for row in rows] == ["1 worker", "2 workers"]
    assert rows[0]["speed-up"] == "1.00x" and ratio_of(rows[1]["speed-up"]) > 0
    assert "worker start, warm numba cache: imports " in out


def test_stability_writes_every_agent_with_each_rule_and_a_rules_file_evaluate_reads(tmp_path, capsys):
    stability = load_script("stability")
    out = tmp_path / "stability"
    assert stability.main(["--quick", "--episodes", "2", "--validation-episodes", "2", "--seconds", "2",
                           "--out", str(out)]) == 0
    report = json.loads((out / "stability.json").read_text())
    agents = set(stability.estimation_agents(ROOT / "models"))
    assert set(report["results"]) == agents
    for entry in report["results"].values():
        assert set(entry) == {"raw", "dwell", "posterior", "posterior say-so"}
    from agents.stability import read_rules

    kinds = {agent.kind for agent in stability.estimation_agents(ROOT / "models").values()}
    assert set(read_rules(out / "rules.json")) == kinds
    assert "| classifier | raw |" in capsys.readouterr().out


def test_cautious_chooses_a_risk_for_every_stating_agent_and_scores_both_sets_and_the_runs(tmp_path, capsys):
    cautious = load_script("cautious")
    out = tmp_path / "cautious"
    assert cautious.main(["--episodes", "2", "--validation-episodes", "2", "--seconds", "2",
                          "--runs", str(ROOT / "models" / "classifier"), "--out", str(out)]) == 0
    report = json.loads((out / "cautious.json").read_text())
    stating = set(cautious.stating_agents(ROOT / "models", []))
    assert stating >= {"classifier", "imm"} and "threshold" not in stating
    assert set(report["results"]) == stating | {"models/classifier"}
    for entry in report["results"].values():
        for which in ("paper", "region"):
            figures = entry[which]
            assert figures["cautious"]["unsafe_overestimate_rate"] <= figures["raw"]["unsafe_overestimate_rate"]
    assert set(report["over_runs"]) == {"classifier"}
    from agents.stability import read_rules

    assert set(read_rules(out / "rules.json")) == {agent.kind for agent in cautious.stating_agents(ROOT / "models",
                                                                                                   []).values()}
    assert "| classifier | paper | raw |" in capsys.readouterr().out


def test_observability_reports_the_bounds_beside_every_agent(tmp_path, capsys):
    observability = load_script("observability")
    out = tmp_path / "observability"
    assert observability.main(["--train-episodes", "2", "--validation-episodes", "2", "--episodes", "2",
                               "--seconds", "2", "--out", str(out)]) == 0
    results = json.loads((out / "observability.json").read_text())["results"]
    bounds = [name for name in results if "bound" in name or "own" in name]
    assert len(bounds) == 4
    for name in set(results) - set(bounds):
        assert set(results[name]["gap_to_bound"]) == set(bounds)
        assert set(results[name]["heldout"]["accuracy_by_region"]) == {"linear", "saturation", "slip"}
    assert "| classifier |" in capsys.readouterr().out


def test_slip_guard_scores_every_threshold_on_validation_and_writes_its_choice(tmp_path, capsys):
    import shutil

    slip_guard = load_script("slip_guard")
    sweep = tmp_path / "sweep"
    shutil.copytree(ROOT / "models" / "ppo-wsp", sweep / "ppo-wsp" / "seed-1")  # a one-seed sweep folder
    out = tmp_path / "guard"
    assert slip_guard.main(["--runs", str(sweep), "--episodes", "2", "--thresholds", "0.05", "--out", str(out)]) == 0
    report = json.loads((out / "slip_guard.json").read_text())
    assert [(r["seed"], r["threshold"]) for r in report["rows"]] == [(1, None), (1, 0.05)]
    assert report["chosen_threshold"] == slip_guard.choose(report["rows"])  # the rule, on the rows written
    assert "| protection |" in capsys.readouterr().out


def test_slip_guard_chooses_the_fewest_events_then_the_highest_utilisation():
    choose = load_script("slip_guard").choose
    def row(threshold, events, utilisation):
        return {"threshold": threshold, "events": events, "utilisation": utilisation}

    rows = [row(None, 3, 0.9), row(0.03, 0, 0.8), row(0.05, 0, 0.85), row(0.05, 0, 0.85), row(0.03, 0, 0.8),
            row(None, 0, 0.9)]
    assert choose(rows) == 0.05  # none slips 3 times in all; of the two without events, 0.05 delivers more


def test_seeking_wsp_scores_the_grid_and_the_conventional_rule_on_validation(tmp_path, capsys, monkeypatch):
    seeking = load_script("seeking_wsp")
    monkeypatch.setattr(seeking, "GRIDS", ({"share": (0.2, 0.35), "back": (0.9,), "rate": (1.0,), "runaway": (0.03,),
                                            "cut": (0.5,), "pivot": (0.5,), "reach_speed": (20.0,),
                                            "spin_factor": (0.0,), "lead": (1.0,), "hold_rise": (0.0,)},
                                           {"share": (0.35,), "back": (0.9,), "rate": (1.0,), "runaway": (0.03,),
                                            "cut": (0.5,), "pivot": (0.5,), "reach_speed": (20.0,),
                                            "spin_factor": (0.0,), "lead": (1.0,), "hold_rise": (0.0,)}))
    # a repeated setting: run once
    monkeypatch.setattr(seeking, "STOP_RAILS", 1)
    monkeypatch.setattr(seeking, "STOP_RUNS", 1)
    out = tmp_path / "seeking"
    assert seeking.main(["--episodes", "1", "--serial", "--out", str(out)]) == 0
    report = json.loads((out / "seeking_wsp.json").read_text())
    assert [(r["part"], r["settings"]["share"]) for r in report["rows"]] == [
        ("traction", 0.2), ("braking", 0.2), ("low-speed", 0.2), ("traction", 0.35), ("braking", 0.35),
        ("low-speed", 0.35)]
    assert set(report["reference"]) == {"traction", "braking", "low-speed", "stopping"}
    assert len(report["settings"]["stopping_rails"]) == 1 and report["stopping"]  # the stopping test ran
    events = sum(report["reference"][m]["events"] for m in ("traction", "braking", "low-speed"))
    chosen, _ = seeking.choose(report["rows"], events,
                               lambda settings: report["stopping"][json.dumps(settings, sort_keys=True)])
    assert report["chosen"] == chosen  # the rule, on the rows written
    assert "| reactive-wsp |" in capsys.readouterr().out


def test_stopping_trace_runs_each_rule_on_the_validation_rails_and_traces_one(tmp_path, capsys):
    trace = load_script("stopping_trace")
    out = tmp_path / "trace"
    assert trace.main(["--runs", "1", "--rails", "2", "--hold-rise", "0.001", "--out", str(out)]) == 0
    report = json.loads((out / "stopping_trace.json").read_text())
    names = ["reactive-wsp", "seeking-wsp", "seeking-wsp, hold_rise 0.001"]
    assert list(report["stopping"]) == list(report["trace"]) == names
    assert report["rules"]["seeking-wsp, hold_rise 0.001"] == {**report["rules"]["seeking-wsp"], "hold_rise": 0.001}
    rails = report["settings"]["rails"]
    assert rails == [c.name for c in load_script("seeking_wsp").stopping_rails(report["settings"]["first_seed"], 2)]
    extension = {name: found["curves"] for name, found in report["stopping"].items()}
    gap = {rail: extension["seeking-wsp"][rail]["stopping_distance_extension"]
           - extension["reactive-wsp"][rail]["stopping_distance_extension"] for rail in rails}
    assert report["settings"]["traced_rail"] == max(gap, key=gap.get)  # where the chosen rule is furthest behind
    rail = report["settings"]["traced_rail"]
    figures = report["trace"]["seeking-wsp"]
    assert figures["creepage_p10_percent"] <= figures["creepage_median_percent"] <= figures["creepage_p90_percent"]
    assert 0 < figures["share_of_peak"] <= 1.0
    assert f"| {rail} |" in capsys.readouterr().out


def test_stopping_trace_refuses_a_hold_outside_its_range_or_an_unknown_rail_before_any_run(tmp_path, monkeypatch):
    trace = load_script("stopping_trace")
    monkeypatch.setattr(trace, "run_stopping", lambda *args, **kwargs: pytest.fail("ran before refusing"))
    for arguments in (["--hold-rise", "1.5"], ["--rail", "no-such-rail"]):
        with pytest.raises(SystemExit):
            trace.main([*arguments, "--out", str(tmp_path / "trace")])
    assert not (tmp_path / "trace").exists()


def test_stopping_trace_ranks_a_rail_the_seeking_rule_never_stopped_furthest_behind():
    behind_by = load_script("stopping_trace").behind_by
    assert behind_by(None, 0.2) == float("inf") and behind_by(0.3, None) == float("-inf")
    assert behind_by(0.0, 0.1) == pytest.approx(-0.1) and behind_by(0.5, 0.4) == pytest.approx(0.1)


def test_seeking_wsp_stopping_rails_are_low_adhesion_training_draws():
    seeking = load_script("seeking_wsp")
    rails = seeking.stopping_rails(1_000_000, 3)
    assert len(rails) == 3
    assert all(r.peak_on_grid(20.0)[1] <= 0.05 + 1e-9 and TRAINING_DISTRIBUTION.could_draw(r) for r in rails)


def _rows(*entries):
    return [{"settings": {"share": share}, "part": mode, "events": events, "utilisation": utilisation}
            for share, per_mode in entries for mode, events, utilisation in per_mode]


ROWS = _rows((0.1, [("traction", 2, 0.95), ("braking", 2, 0.95)]),   # best, but 4 events
             (0.2, [("traction", 1, 0.85), ("braking", 1, 0.87)]),   # 2 events, mean 0.86
             (0.35, [("traction", 0, 0.80), ("braking", 0, 0.80)]))


def _stops(stopped):
    """A stopping test whose stopped share per share setting is ``stopped``."""
    return lambda settings: {"stopped_share": stopped[settings["share"]]}


def test_seeking_wsp_chooses_the_best_utilisation_within_the_conventional_events():
    choose = load_script("seeking_wsp").choose
    every = _stops({0.1: 1.0, 0.2: 1.0, 0.35: 1.0})
    assert choose(ROWS, 2, every)[0] == {"share": 0.2}
    assert choose(ROWS, 0, every)[0] == {"share": 0.35}


def test_seeking_wsp_passes_over_a_setting_that_does_not_stop_every_run():
    choose = load_script("seeking_wsp").choose
    chosen, tested = choose(ROWS, 2, _stops({0.1: 1.0, 0.2: 0.5, 0.35: 1.0}))
    assert chosen == {"share": 0.35}
    assert len(tested) == 2  # the stopping test ran down the order only as far as the choice


def test_seeking_wsp_without_a_setting_that_stops_takes_the_most_stopped():
    choose = load_script("seeking_wsp").choose
    assert choose(ROWS, 2, _stops({0.1: 1.0, 0.2: 0.5, 0.35: 0.75}))[0] == {"share": 0.35}


def test_seeking_wsp_without_a_setting_within_the_events_takes_the_fewest():
    choose = load_script("seeking_wsp").choose
    chosen, tested = choose(ROWS, -1, _stops({0.1: 1.0, 0.2: 1.0, 0.35: 1.0}))
    assert chosen == {"share": 0.35} and not tested  # 0 events; the stopping test never ran


def test_seeking_wsp_low_speed_part_starts_slow_under_a_high_demand():
    config = load_script("seeking_wsp").part_config("low-speed")
    assert config.mode == "traction" and config.speed_range == (6.0, 8.0) and config.demand_mix == (0.0, 0.0, 1.0)


def test_seeking_wsp_runs_the_low_speed_part_slow_on_half_the_episodes(monkeypatch):
    seeking = load_script("seeking_wsp")
    calls = []

    def run_traction(agent, episodes, first, config):
        calls.append((episodes, first, config.mode, config.speed_range, config.demand_mix))
        return None

    monkeypatch.setattr(seeking, "run_traction", run_traction)
    monkeypatch.setattr(seeking, "traction_metrics", lambda run, config: {"utilisation": 0.5, "slip_events": 0,
                                                                          "beyond_peak_share": 0.0})
    figures = seeking.validation_figures(None, 8, 123)
    assert list(figures) == ["traction", "braking", "low-speed"]
    default = make_config()
    assert calls == [(8, 123, "traction", default.speed_range, default.demand_mix),
                     (8, 123, "braking", default.speed_range, default.demand_mix),
                     (4, 123, "traction", (6.0, 8.0), (0.0, 0.0, 1.0))]
