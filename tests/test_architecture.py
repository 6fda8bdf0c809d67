"""Claims about the package's shape: imports run only downward through the layers, offline estimation never
imports the environments, no env module is another env's helper library, every subpackage declares a sorted
``__all__`` of names it really exports, every error is a WheelrailError, and importing the package leaves
matplotlib's backend and torch alone."""

from __future__ import annotations

import ast
import builtins
import importlib
import json
import subprocess
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "wheelrail_env"

#: The layers, lowest first; a module may import from its own layer and the ones below it. The base modules
#: (errors, _jit, _figure) sit under everything; recorded data and the environments are siblings on top of
#: estimation, and neither imports the other; the tools sit on everything.
LAYERS = {"base": 0, "physics": 1, "estimation": 2, "recorded": 3, "envs": 3, "tools": 4, "package": 5}
SIBLINGS_APART = {("recorded", "envs"), ("envs", "recorded")}


def layer_of(module: str) -> str:
    """The layer of a dotted module name inside wheelrail_env."""
    parts = module.split(".")
    if len(parts) == 1:
        return "package"  # wheelrail_env itself (its __init__ gathers every layer)
    if parts[1] in LAYERS:
        return parts[1]
    if parts[1] == "__main__":
        return "package"
    return "base"


def module_name(path: Path, package: Path = PACKAGE) -> str:
    parts = list(path.relative_to(package.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def imported_modules(path: Path, package_root: Path = PACKAGE) -> list[tuple[int, str]]:
    """(line, absolute module) of every import of a wheelrail_env module in the file, lazy ones included."""
    name = module_name(path, package_root)
    package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    found = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            targets = [target] if node.module else [f"{target}.{alias.name}" for alias in node.names]
            found += [(node.lineno, t) for t in targets if t.startswith("wheelrail_env")]
        elif isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names if alias.name.startswith("wheelrail_env")]
    return found


MODULES = sorted(p for p in PACKAGE.rglob("*.py"))


def upward_imports(paths: list[Path], package_root: Path = PACKAGE) -> list[str]:
    """The imports among ``paths`` that run upward, or across the recorded/envs divide."""
    wrong = []
    for path in paths:
        source = layer_of(module_name(path, package_root))
        for line, target in imported_modules(path, package_root):
            destination = layer_of(target)
            if LAYERS[destination] > LAYERS[source] or (source, destination) in SIBLINGS_APART:
                wrong.append(f"{path.relative_to(package_root.parent)}:{line} ({source}) imports {target} "
                             f"({destination})")
    return wrong


def test_imports_run_only_downward():
    assert not upward_imports(MODULES)


def test_the_check_catches_an_upward_import(tmp_path):
    physics = PACKAGE / "physics" / "creep.py"
    fake = tmp_path / "wheelrail_env" / "physics" / "creep.py"
    fake.parent.mkdir(parents=True)
    fake.write_text(physics.read_text() + "\n    from ..envs.fleet import WheelsetFleet\n"
                    .replace("\n    from", "\nif True:\n    from"))  # a lazy import counts too
    assert len(upward_imports([fake], tmp_path / "wheelrail_env")) == 1
    assert not upward_imports([physics])


def test_no_environment_module_imports_another_environment():
    envs = {"adhesion_env", "traction_env", "vector_env"}
    for path in (PACKAGE / "envs").glob("*.py"):
        for line, target in imported_modules(path):
            assert not (path.stem in envs and target.split(".")[-1] in envs - {path.stem}), \
                f"{path.name}:{line} imports {target}"


SUBPACKAGES = ["wheelrail_env", "wheelrail_env.physics", "wheelrail_env.estimation", "wheelrail_env.recorded",
               "wheelrail_env.envs", "wheelrail_env.tools"]


@pytest.mark.parametrize("name", SUBPACKAGES)
def test_every_subpackage_declares_a_sorted_all_of_real_names(name):
    module = importlib.import_module(name)
    names = list(module.__all__)
    assert names == sorted(names), f"{name}.__all__ is not sorted"
    assert len(set(names)) == len(names)
    assert all(hasattr(module, n) for n in names)


def test_every_exception_class_of_the_package_is_a_wheelrail_error():
    import inspect

    import wheelrail_env
    from wheelrail_env.errors import WheelrailError

    found = []
    for path in MODULES:
        name = module_name(path)
        if name.endswith("__main__"):
            continue
        module = importlib.import_module(name)
        for _, cls in inspect.getmembers(module, inspect.isclass):
            if issubclass(cls, BaseException) and cls.__module__.startswith("wheelrail_env"):
                found.append(cls)
                assert issubclass(cls, WheelrailError), f"{cls.__module__}.{cls.__name__}"
    assert wheelrail_env.ConfigError in found


def test_the_package_ships_its_type_marker():
    assert (PACKAGE / "py.typed").is_file()


def test_importing_the_package_keeps_the_matplotlib_backend_and_loads_no_torch():
    code = ("import json, sys; import matplotlib; matplotlib.use('svg'); import wheelrail_env; "
            "from wheelrail_env.tools.plotting import plot_table1; import matplotlib; "
            "print(json.dumps([matplotlib.get_backend(), 'torch' in sys.modules, "
            "'matplotlib.pyplot' in sys.modules]))")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    backend, torch_loaded, pyplot_loaded = json.loads(result.stdout)
    assert backend == "svg" and not torch_loaded and not pyplot_loaded


def test_frames_and_figures_draw_without_pyplot(tmp_path):
    code = ("import sys, gymnasium as gym, wheelrail_env; "
            "env = gym.make('WheelRail/AdhesionEstimation-v0', render_mode='rgb_array', episode_seconds=0.5); "
            "env.reset(seed=0); frame = env.render(); "
            "print(frame.shape, 'matplotlib.pyplot' in sys.modules)")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert result.stdout.split(")")[-1].strip() == "False"


def test_every_exception_the_package_raises_is_a_wheelrail_error():
    """Each ``raise Name(...)`` in the package names a WheelrailError subclass (module __getattr__'s
    AttributeError is Python's protocol, not an error of ours)."""
    from wheelrail_env.errors import WheelrailError

    wrong = []
    for path in MODULES:
        name = module_name(path)
        if name.endswith("__main__"):
            continue
        module = importlib.import_module(name)
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Raise) and isinstance(node.exc, ast.Call):
                func = node.exc.func
                dotted = ast.unparse(func)
                if dotted == "AttributeError" or not isinstance(func, (ast.Name, ast.Attribute)):
                    continue
                first, *rest = dotted.split(".")
                target = getattr(module, first, getattr(builtins, first, None))
                for part in rest:
                    target = getattr(target, part, None)
                if target is None:
                    continue  # a method call such as entry.fail(...), checked by its own tests
                if not (isinstance(target, type) and issubclass(target, WheelrailError)):
                    wrong.append(f"{path.name}:{node.lineno} raises {dotted}")
    assert not wrong
