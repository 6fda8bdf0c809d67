"""Claim: every Python example in the README and docs/ runs as written."""

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCUMENTS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
EXAMPLES = [(path.name, index, code) for path in DOCUMENTS
            for index, code in enumerate(re.findall(r"```python\n(.*?)```", path.read_text(), re.S))]


@pytest.mark.parametrize("name,index,code", EXAMPLES, ids=[f"{name}-{index}" for name, index, _ in EXAMPLES])
def test_documented_example_runs(name, index, code, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    exec(compile(code, f"{name}[{index}]", "exec"), {})


def test_there_are_examples_to_run():
    assert len(EXAMPLES) >= 2


def test_every_environment_option_is_documented():
    from dataclasses import fields

    from wheelrail_env.envs.config import EnvConfig

    text = (ROOT / "docs" / "environments.md").read_text()
    missing = [f.name for f in fields(EnvConfig) if f"| `{f.name}` |" not in text]
    assert not missing, f"options missing from docs/environments.md: {missing}"


def test_every_registered_id_is_documented():
    from wheelrail_env.envs.registration import ENVIRONMENTS

    text = (ROOT / "docs" / "environments.md").read_text()
    assert all(f"`{env_id}`" in text for env_id in ENVIRONMENTS)
