"""Loading an agent runs no code from its folder (issue #14): a stable-baselines3 archive whose ``data`` carries a
cloudpickled payload, a pickled payload as the classifier's weights, a changed byte in a shipped model file, a
model file of another algorithm and every other broken folder end in an AgentError naming the file, and the
payload never runs."""

from __future__ import annotations

import base64
import hashlib
import io
import json
import pickle
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import cloudpickle
import gymnasium as gym
import numpy as np
import pytest
import torch

from agents import AgentError, PPOEstimator, ReactiveWSP, TorchClassifier, load_agent, trust_folder

ROOT = Path(__file__).resolve().parents[2]
MODELS = ROOT / "models"
SHIPPED = sorted(p for p in MODELS.glob("*") if (p / "agent.json").exists())
#: Every model file shipped in models/ (agent.json aside): (folder name, file name).
MODEL_FILES = [(folder.name, name) for folder in SHIPPED for name in json.loads(
    (folder / "agent.json").read_text()).get("files", {})]


class Payload:
    """Unpickling it calls open(marker, "w"): the marker file exists if, and only if, the payload ran."""

    def __init__(self, marker: Path) -> None:
        self.marker = str(marker)

    def __reduce__(self):
        return open, (self.marker, "w")


def _copy(name: str, tmp_path: Path) -> Path:
    return Path(shutil.copytree(MODELS / name, tmp_path / name))


def _record(folder: Path) -> dict:
    return json.loads((folder / "agent.json").read_text())


def _write_record(folder: Path, record: dict) -> None:
    (folder / "agent.json").write_text(json.dumps(record, indent=2) + "\n")


def _rehash(folder: Path) -> None:
    """Record the sha256 of the folder's model files as they are now: an attacker who hands over the whole
    folder writes agent.json too, so the hash alone must not be what stops them."""
    record = _record(folder)
    record["files"] = {name: hashlib.sha256((folder / name).read_bytes()).hexdigest() for name in record["files"]}
    _write_record(folder, record)


def _legacy(folder: Path) -> None:
    """Make ``folder`` look as an older wheelrail saved a policy: agent.json without hashes or network
    description, and no policy.pt (the network was stable-baselines3's model.zip)."""
    record = _record(folder)
    record.pop("files")
    record["settings"].pop("policy", None)
    _write_record(folder, record)
    (folder / "policy.pt").unlink(missing_ok=True)


def _serialized(obj) -> dict:
    """An entry of stable-baselines3's ``data`` JSON as its save_util writes an object it cannot put in JSON."""
    return {":type:": f"<class '{type(obj).__name__}'>", ":serialized:": base64.b64encode(cloudpickle.dumps(obj))
            .decode()}


def _malicious_archive(path: Path, marker: Path) -> None:
    """A model.zip laid out as stable-baselines3 saves PPO (data, policy.pth, version), whose data JSON carries a
    cloudpickled payload in the entries PPO.load deserialises (policy class, spaces, schedules)."""
    state = torch.load(MODELS / "ppo" / "policy.pt", weights_only=True)
    data = {"policy_class": _serialized(Payload(marker)), "observation_space": _serialized(Payload(marker)),
            "action_space": _serialized(Payload(marker)), "lr_schedule": _serialized(Payload(marker)),
            "policy_kwargs": {"net_arch": [128, 128]}, "n_envs": 16, "verbose": 0}
    weights = io.BytesIO()
    torch.save(state, weights)
    with zipfile.ZipFile(path, "w") as archive:
        archive.writestr("data", json.dumps(data))
        archive.writestr("policy.pth", weights.getvalue())
        archive.writestr("_stable_baselines3_version", "2.9.2")


#: Inputs of the shipped adhesion policies: 4 stacked observations of 8 features and the fed-back answer's 4.
STACKED = 4 * (8 + 4)


class _Stacked(gym.Env):
    """Spaces of the shipped adhesion policies (STACKED inputs, 4 classes), enough to build an SB3 model."""

    observation_space = gym.spaces.Box(-100.0, 100.0, (STACKED,), np.float32)
    action_space = gym.spaces.Discrete(4)

    def reset(self, *, seed=None, options=None):
        return np.zeros(STACKED, np.float32), {}

    def step(self, action):
        return np.zeros(STACKED, np.float32), 0.0, True, False, {}


# -- the attack of the issue ---------------------------------------------------------------------------------
@pytest.mark.parametrize("layout", ["current", "legacy"])
def test_archive_with_a_serialized_payload_is_refused_and_never_runs(layout, tmp_path):
    folder = _copy("ppo", tmp_path)
    if layout == "legacy":
        _legacy(folder)
    marker = tmp_path / "marker"
    _malicious_archive(folder / "model.zip", marker)
    with pytest.raises(AgentError) as error:
        load_agent(folder)
    assert str(folder / "model.zip") in str(error.value)
    assert not marker.exists(), "loading ran the payload"


def test_evaluate_refuses_the_archive_with_a_one_line_error(tmp_path):
    folder = _copy("ppo", tmp_path)
    _legacy(folder)
    marker = tmp_path / "marker"
    _malicious_archive(folder / "model.zip", marker)
    completed = subprocess.run([sys.executable, "evaluate.py", "--runs", str(folder), "--no-baselines",
                                "--episodes", "1", "--seconds", "0.2", "--out", str(tmp_path / "out")],
                               cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert completed.returncode != 0
    lines = completed.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and "model.zip" in lines[0], completed.stderr
    assert "Traceback" not in completed.stderr + completed.stdout
    assert not marker.exists(), "evaluate.py ran the payload"


@pytest.mark.parametrize("writer", ["torch.save", "pickle"])
def test_pickled_payload_as_classifier_weights_is_refused(writer, tmp_path):
    folder = _copy("classifier", tmp_path)
    marker = tmp_path / "marker"
    with open(folder / "model.pt", "wb") as file:
        if writer == "torch.save":
            torch.save({"body.0.weight": Payload(marker)}, file)
        else:
            pickle.dump(Payload(marker), file)
    _rehash(folder)  # the hash matches: the reader itself must refuse
    with pytest.raises(AgentError) as error:
        load_agent(folder)
    assert str(folder / "model.pt") in str(error.value) and "\n" not in str(error.value)
    assert not marker.exists(), "loading ran the payload"


# -- hashes ----------------------------------------------------------------------------------------------------
def test_every_shipped_folder_loads_and_its_hashes_verify():
    assert {folder for folder, _ in MODEL_FILES} == {"classifier", "ppo", "dqn", "ppo-wsp", "ppo-wsp-braking",
                                                        "ppo-wsp-braking-seeking", "ppo-wsp-seeking"}
    for folder in SHIPPED:
        record = _record(folder)
        agent = load_agent(folder)
        assert record["files"] == {name: hashlib.sha256((folder / name).read_bytes()).hexdigest()
                                   for name in type(agent).model_files}
        assert not (folder / "model.zip").exists()


@pytest.mark.parametrize("folder,name", MODEL_FILES, ids=[f"{f}/{n}" for f, n in MODEL_FILES])
def test_a_changed_byte_in_a_shipped_model_file_is_refused(folder, name, tmp_path):
    copy = _copy(folder, tmp_path)
    content = bytearray((copy / name).read_bytes())
    content[len(content) // 2] ^= 0x01
    (copy / name).write_bytes(bytes(content))
    with pytest.raises(AgentError, match="sha256") as error:
        load_agent(copy)
    assert str(copy / name) in str(error.value)


def test_a_folder_without_hashes_is_refused_until_trusted(tmp_path):
    folder = _copy("threshold", tmp_path)
    record = _record(folder)
    del record["files"]
    _write_record(folder, record)
    with pytest.raises(AgentError, match="trust_folder") as error:
        load_agent(folder)
    assert str(folder / "agent.json") in str(error.value)
    trust_folder(folder)
    assert _record(folder)["files"] == {}
    assert load_agent(folder).settings() == load_agent(MODELS / "threshold").settings()


def test_save_records_the_hash_of_every_model_file(tmp_path):
    features = tuple(_record(MODELS / "reactive-wsp")["feature_names"])
    assert _record(ReactiveWSP(features).save(tmp_path / "rule"))["files"] == {}
    classifier = TorchClassifier(tuple(_record(MODELS / "classifier")["feature_names"]))
    folder = classifier.save(tmp_path / "classifier")
    assert _record(folder)["files"] == {"model.pt": hashlib.sha256((folder / "model.pt").read_bytes()).hexdigest()}
    load_agent(folder)


# -- a model file of another algorithm ---------------------------------------------------------------------------
def test_dqn_archive_in_a_ppo_folder_is_refused(tmp_path):
    from stable_baselines3 import DQN

    folder = _copy("ppo", tmp_path)
    _legacy(folder)
    DQN("MlpPolicy", _Stacked(), policy_kwargs={"net_arch": [128, 128]}, device="cpu").save(folder / "model.zip")
    with pytest.raises(AgentError) as error:
        load_agent(folder)
    assert str(folder / "model.zip") in str(error.value)


@pytest.mark.parametrize("rehash", [False, True], ids=["as-is", "rehashed"])
def test_dqn_weights_in_a_ppo_folder_are_refused(rehash, tmp_path):
    folder = _copy("ppo", tmp_path)
    shutil.copy(MODELS / "dqn" / "policy.pt", folder / "policy.pt")
    if rehash:
        _rehash(folder)
    with pytest.raises(AgentError, match="sha256" if not rehash else "another network") as error:
        load_agent(folder)
    assert str(folder / "policy.pt") in str(error.value)


def test_dqn_network_description_in_a_ppo_folder_is_refused(tmp_path):
    folder = _copy("ppo", tmp_path)
    record = _record(folder)
    record["settings"]["policy"] = _record(MODELS / "dqn")["settings"]["policy"]
    _write_record(folder, record)
    shutil.copy(MODELS / "dqn" / "policy.pt", folder / "policy.pt")
    _rehash(folder)
    with pytest.raises(AgentError, match="DQNPolicy") as error:
        load_agent(folder)
    assert str(folder / "agent.json") in str(error.value)


# -- every other broken folder -------------------------------------------------------------------------------
def _settings(change):
    def apply(folder: Path) -> None:
        record = _record(folder)
        change(record["settings"])
        _write_record(folder, record)
    return apply


def _text(text):
    def apply(folder: Path) -> None:
        (folder / "agent.json").write_text(text)
    return apply


def _file(name, content):
    def apply(folder: Path) -> None:
        (folder / name).write_bytes(content)
        _rehash(folder)
    return apply


def _remove(name):
    def apply(folder: Path) -> None:
        (folder / name).unlink()
    return apply


def _obs_var_nan(folder: Path) -> None:
    text = (folder / "agent.json").read_text()
    record = json.loads(text)
    record["settings"]["obs_var"][3] = float("nan")
    (folder / "agent.json").write_text(json.dumps(record, indent=2))  # Python writes the non-JSON NaN


def _spec(change):
    return _settings(lambda s: change(s["policy"]))


BROKEN = {
    "missing agent.json": ("ppo", _remove("agent.json"), "agent.json"),
    "agent.json not JSON": ("ppo", _text("{not json"), "agent.json"),
    "agent.json not an object": ("ppo", _text("[1, 2]"), "agent.json"),
    "unknown kind": ("ppo", lambda f: _write_record(f, {**_record(f), "kind": "x"}), "agent.json"),
    "wrong task": ("ppo", lambda f: _write_record(f, {**_record(f), "task": "traction"}), "agent.json"),
    "unknown env_model": ("ppo", lambda f: _write_record(f, {**_record(f), "env_model": "toy"}), "agent.json"),
    "NaN in obs_var": ("ppo", _obs_var_nan, "agent.json"),
    "obs_mean of the wrong shape": ("ppo", _settings(lambda s: s["obs_mean"].pop()), "agent.json"),
    "unknown setting": ("ppo", _settings(lambda s: s.update(gamma=0.5)), "agent.json"),
    "no network description": ("ppo", _settings(lambda s: s.pop("policy")), "agent.json"),
    "unlisted activation": ("ppo", _spec(lambda p: p["kwargs"].update(activation_fn="os.system")), "agent.json"),
    "unknown policy argument": ("ppo", _spec(lambda p: p["kwargs"].update(features_extractor="x")), "agent.json"),
    "observation space of the wrong size": ("ppo", _spec(lambda p: p["observation_space"].update(
        shape=[8], low=[0.0] * 8, high=[1.0] * 8)), "agent.json"),
    "continuous action for an estimate": ("ppo", _spec(lambda p: p.update(
        action_space={"type": "Box", "shape": [1], "low": [-1.0], "high": [1.0], "dtype": "float32"})),
        "agent.json"),
    "wider network than the weights": ("ppo", _spec(lambda p: p["kwargs"].update(net_arch=[64, 64])), "policy.pt"),
    "missing policy.pt": ("ppo", _remove("policy.pt"), "policy.pt"),
    "policy.pt not a torch file": ("ppo", _file("policy.pt", b"\x00" * 64), "policy.pt"),
    "policy.pt a corrupt zip": ("ppo", _file("policy.pt", (MODELS / "ppo" / "policy.pt").read_bytes()[:5000]),
                                "policy.pt"),
    "policy.pt a tensor, not a state dict": ("ppo", lambda f: (torch.save(torch.zeros(3), f / "policy.pt"),
                                                               _rehash(f)), "policy.pt"),
    "NaN weight": ("ppo", lambda f: (torch.save({k: v * np.nan for k, v in torch.load(
        f / "policy.pt", weights_only=True).items()}, f / "policy.pt"), _rehash(f)), "policy.pt"),
    "a corrupt model.zip beside": ("ppo", lambda f: (f / "model.zip").write_bytes(b"not a zip"), "model.zip"),
    "files lists another file": ("ppo", lambda f: _write_record(f, {**_record(f), "files": {"model.zip": "0"}}),
                                 "agent.json"),
    "classifier mean of the wrong shape": ("classifier", _settings(lambda s: s["mean"].append(0.0)), "agent.json"),
    "classifier std of zero": ("classifier", _settings(lambda s: s["std"].__setitem__(0, 0.0)), "agent.json"),
    "classifier hidden layers unlike the weights": ("classifier", _settings(
        lambda s: s["config"].update(hidden=[64, 64])), "model.pt"),
    "classifier unknown config field": ("classifier", _settings(lambda s: s["config"].update(depth=3)),
                                        "agent.json"),
    "threshold rule of a missing filter": ("threshold", _settings(lambda s: s["rules"][0].update(winner=9)),
                                           "agent.json"),
    "threshold rule of filter 0": ("threshold", _settings(lambda s: s["rules"][0].update(winner=0)), "agent.json"),
    "threshold rule of a class too many": ("threshold", _settings(lambda s: s["rules"][0].update(high_class=4)),
                                           "agent.json"),
    "imm band rows unlike the edges": ("imm", _settings(lambda s: s["band_log_mean"].pop()), "agent.json"),
    "reactive cut above 1": ("reactive-wsp", _settings(lambda s: s.update(cut=2.0)), "agent.json"),
}


@pytest.mark.parametrize("case", sorted(BROKEN))
def test_every_broken_folder_is_an_agent_error_naming_the_file(case, tmp_path):
    name, breaking, culprit = BROKEN[case]
    folder = _copy(name, tmp_path)
    breaking(folder)
    with pytest.raises(AgentError) as error:
        load_agent(folder)
    message = str(error.value)
    assert str(folder / culprit) in message and "\n" not in message, message


def test_loading_the_kind_of_another_folder_is_refused():
    with pytest.raises(AgentError, match="'dqn' agent, not a 'ppo' one") as error:
        PPOEstimator.load(MODELS / "dqn")
    assert str(MODELS / "dqn" / "agent.json") in str(error.value)


# -- the way out for a trusted older folder --------------------------------------------------------------------
def test_trust_folder_converts_a_trusted_archive_exactly(tmp_path):
    from stable_baselines3 import PPO

    folder = _copy("ppo", tmp_path)
    settings = _record(folder)["settings"]
    model = PPO("MlpPolicy", _Stacked(), policy_kwargs={"net_arch": [128, 128]}, n_steps=64, batch_size=64,
                device="cpu")
    model.policy.load_state_dict(torch.load(MODELS / "ppo" / "policy.pt", weights_only=True))
    _legacy(folder)
    model.save(folder / "model.zip")  # the archive an older wheelrail wrote, from the shipped weights
    with pytest.raises(AgentError, match="trust_folder"):
        load_agent(folder)
    converted = trust_folder(folder)
    assert not (folder / "model.zip").exists() and (folder / "policy.pt").exists()
    shipped = load_agent(MODELS / "ppo")
    observations = np.random.default_rng(0).uniform(0.0, 2.0, (20, 64, shipped.n_features))
    for step, batch in enumerate(observations):
        np.testing.assert_array_equal(shipped.predict(batch, episode_start=step == 0),
                                      converted.predict(batch, episode_start=step == 0))
    assert load_agent(folder).settings()["obs_mean"] == settings["obs_mean"]
