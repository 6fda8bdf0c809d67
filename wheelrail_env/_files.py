"""Reading the package's input files safely: regular files only (a FIFO or a device would block or never end),
bounded in size, JSON parsed without recursion limits blowing up, with no NaN or Infinity constants and no
integers of thousands of digits. Every refusal is one ``ValueError`` subclass chosen by the caller, naming the
file; nothing here executes code from a file (json only, never pickle).

The layers above use :func:`read_json` for curve files, calibrations and agent folders, and
:func:`check_regular_file` before streaming a CSV recording.
"""

from __future__ import annotations

import json
import os
import stat
from typing import Any

from .errors import WheelrailError

#: Largest JSON input file read, bytes: curve files, calibrations and agent.json are kilobytes.
MAX_JSON_BYTES = 64 * 1024 * 1024
#: Deepest nesting of arrays and objects accepted: the package's documents nest 4 levels.
MAX_JSON_DEPTH = 64
#: Most digits of an integer literal: a float64 holds about 17 significant digits.
MAX_INTEGER_DIGITS = 40


def check_regular_file(path: str | os.PathLike[str], error: type[Exception], what: str) -> None:
    """``error`` naming ``path`` unless it is an existing regular file (not a folder, FIFO, socket or device)."""
    source = os.fspath(path)
    try:
        mode = os.stat(source).st_mode
    except OSError as failure:
        raise error(f"{what} {source}: cannot be read ({failure.strerror or failure})") from None
    if not stat.S_ISREG(mode):
        kind = "a folder" if stat.S_ISDIR(mode) else "a FIFO" if stat.S_ISFIFO(mode) else "not a regular file"
        raise error(f"{what} {source}: is {kind}; give a regular file")


def _depth(text: str) -> int:
    """Deepest nesting of [ and { in JSON text, outside strings."""
    depth = deepest = 0
    in_string = escaped = False
    for char in text:
        if in_string:
            if escaped:
                escaped = False
            elif char == "\\":
                escaped = True
            elif char == '"':
                in_string = False
        elif char == '"':
            in_string = True
        elif char in "[{":
            depth += 1
            deepest = max(deepest, depth)
        elif char in "]}":
            depth -= 1
    return deepest


class _HostileJSONError(WheelrailError, ValueError):
    """Raised inside the JSON parser's hooks; parse_json turns it into the caller's error."""


def _refuse_constant(name: str) -> Any:
    raise _HostileJSONError(f"holds {name}, which is not JSON (write a number, or leave the entry out)")


def _integer(text: str) -> int:
    if len(text.lstrip("-")) > MAX_INTEGER_DIGITS:
        raise _HostileJSONError(f"holds an integer of {len(text.lstrip('-'))} digits (at most {MAX_INTEGER_DIGITS})")
    return int(text)


def parse_json(text: str, error: type[Exception], source: str, what: str) -> Any:
    """The JSON document in ``text``; ``error`` naming ``source`` for invalid, too deep or hostile JSON."""
    depth = _depth(text)
    if depth > MAX_JSON_DEPTH:
        raise error(f"{what} {source}: nests {depth} levels deep (at most {MAX_JSON_DEPTH})")
    try:
        return json.loads(text, parse_constant=_refuse_constant, parse_int=_integer)
    except json.JSONDecodeError as failure:
        raise error(f"{what} {source}: invalid JSON at line {failure.lineno}, column {failure.colno}: "
                    f"{failure.msg}") from None
    except (ValueError, RecursionError) as failure:
        raise error(f"{what} {source}: {failure}") from None


def read_json(path: str | os.PathLike[str], error: type[Exception], what: str) -> Any:
    """The JSON document in the file ``path`` (a regular UTF-8 file of at most MAX_JSON_BYTES); ``error``
    naming the file and the problem for anything else."""
    source = os.fspath(path)
    check_regular_file(source, error, what)
    try:
        size = os.stat(source).st_size
        if size > MAX_JSON_BYTES:
            raise error(f"{what} {source}: is {size} bytes, more than the {MAX_JSON_BYTES} a JSON input may have")
        with open(source, encoding="utf-8") as file:
            text = file.read()
    except OSError as failure:
        raise error(f"{what} {source}: cannot be read ({failure.strerror or failure})") from None
    except UnicodeDecodeError as failure:
        raise error(f"{what} {source}: is not UTF-8 text ({failure.reason})") from None
    return parse_json(text, error, source, what)
