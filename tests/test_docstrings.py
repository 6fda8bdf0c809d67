"""Claim: the estimators' class docstrings document their constructors numpydoc-style: a Parameters section
naming every parameter of ``__init__``, in the signature's order and no other, each with a description."""

from __future__ import annotations

import inspect
import re

import pytest

from wheelrail_env.estimation.bank import FilterBank
from wheelrail_env.estimation.imm import IMMEstimator
from wheelrail_env.recorded.estimate import AdhesionEstimator

DOCUMENTED = [FilterBank, IMMEstimator, AdhesionEstimator]


def sections(doc: str) -> dict[str, list[str]]:
    """The numpydoc sections of a docstring: heading -> its lines (a heading is a line underlined with dashes)."""
    lines = doc.splitlines()
    found: dict[str, list[str]] = {}
    current = None
    for index, line in enumerate(lines):
        if index + 1 < len(lines) and line.strip() and re.fullmatch(r"-{3,}", lines[index + 1].strip()):
            current = line.strip()
            found[current] = []
        elif current is not None and not re.fullmatch(r"-{3,}", line.strip()):
            found[current].append(line)
    return found


def documented_parameters(doc: str) -> list[tuple[str, str, str]]:
    """(name, type, description) of each entry "name : type" of the Parameters section."""
    entries: list[tuple[str, str, str]] = []
    for line in sections(doc).get("Parameters", []):
        match = re.fullmatch(r"(\w+) : (.+)", line)
        if match:
            entries.append((match[1], match[2], ""))
        elif line.startswith("    ") and entries:
            name, kind, text = entries[-1]
            entries[-1] = (name, kind, f"{text} {line.strip()}".strip())
    return entries


@pytest.mark.parametrize("cls", DOCUMENTED, ids=lambda cls: cls.__name__)
def test_the_class_docstring_documents_every_constructor_parameter(cls):
    doc = inspect.getdoc(cls)
    assert doc and "Parameters" in sections(doc), f"{cls.__name__} has no Parameters section"
    parameters = [name for name in inspect.signature(cls.__init__).parameters if name != "self"]
    entries = documented_parameters(doc)
    assert [name for name, _, _ in entries] == parameters
    assert all(kind and len(text) > 20 for _, kind, text in entries), entries


@pytest.mark.parametrize("cls", DOCUMENTED, ids=lambda cls: cls.__name__)
def test_the_class_docstring_names_the_errors_the_constructor_raises(cls):
    raises = sections(inspect.getdoc(cls)).get("Raises", [])
    named = [line for line in raises if re.fullmatch(r"\w+Error", line)]
    assert named and all(line.startswith("    ") or line in named for line in raises if line.strip())


def test_the_section_reader_sees_a_missing_parameter():
    doc = "Summary.\n\nParameters\n----------\nalpha : float\n    The first, a long enough description.\n"
    assert [name for name, _, _ in documented_parameters(doc)] == ["alpha"]
    assert documented_parameters("Summary.\n\nalpha : float\n    Not under a Parameters heading.\n") == []
