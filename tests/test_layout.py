"""The package layout: imports point one way (the env knows nothing of planners or agents,
planners nothing of agents), no module imports its importer (no circle, counting imports
inside functions too), every module imports in a fresh interpreter, and the old flat module
paths of ``agents`` are gone."""
import ast
import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("logpush_env", "planners", "agents")


def modules() -> dict:
    """Module name -> source path, for every module of the three packages."""
    found = {}
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            parts = path.relative_to(ROOT).with_suffix("").parts
            found[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    return found


def imports_of(name: str, path: Path, known) -> set:
    """The package modules that ``name`` imports anywhere in its source (relative imports resolved)."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join(anchor + ([base] if base else []))
            targets = [base] + [f"{base}.{a.name}" for a in node.names]
        else:
            continue
        out.update(t for t in targets if t in known and t != name)
    return out


@pytest.fixture(scope="module")
def graph():
    known = modules()
    return {name: imports_of(name, path, known) for name, path in known.items()}


def cycle(graph) -> list:
    """One import circle as a list of modules, or [] (depth-first search)."""
    state, stack = {}, []

    def visit(node):
        state[node] = "open"
        stack.append(node)
        for nxt in sorted(graph[node]):
            if state.get(nxt) == "open":
                return stack[stack.index(nxt):] + [nxt]
            if nxt not in state and (found := visit(nxt)):
                return found
        stack.pop()
        state[node] = "done"
        return []

    for node in sorted(graph):
        if node not in state and (found := visit(node)):
            return found
    return []


def test_the_cycle_finder_finds_a_circle():
    assert cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert cycle({"a": {"b"}, "b": set()}) == []


def test_no_module_imports_its_importer(graph):
    assert cycle(graph) == []


def test_subpackages_of_agents_import_each_other_one_way(graph):
    """Between the rooms of agents/ (and its top-level modules) the imports form no circle either."""
    def room(name):
        parts = name.split(".")
        return ".".join(parts[:2]) if len(parts) > 1 else name

    rooms = {}
    for name, targets in graph.items():
        if name.startswith("agents."):
            rooms.setdefault(room(name), set()).update(room(t) for t in targets
                                                       if t.startswith("agents.") and room(t) != room(name))
    assert cycle(rooms) == []


@pytest.mark.parametrize("low, high", [("logpush_env", ("planners", "agents")), ("planners", ("agents",))])
def test_arrows_point_down(graph, low, high):
    upward = {(name, t) for name, targets in graph.items() if name.split(".")[0] == low
              for t in targets if t.split(".")[0] in high}
    assert not upward


@pytest.fixture(scope="module")
def fresh_interpreter():
    """One new interpreter for the two checks below (an interpreter's start and its imports
    cost seconds): the ``train`` parser with only the imports that it makes, then every module
    imported one after the other, then the full parser.  Its stdout: ``imported`` once every
    module imported, then the parsers' JSON line; stderr: the traceback of what failed."""
    names = sorted(n for n in modules() if not n.endswith("__main__"))
    code = ("import sys, json\nfrom importlib.metadata import entry_points\nfrom logpush_env.cli import PLUGIN_GROUP, "
            "build_parser\nparser = build_parser('train')\nheavy = [m for m in ('torch', 'casadi', 'rliable') "
            "if m in sys.modules]\ncommands = lambda p: sorted(p._subparsers._group_actions[0].choices)\n"
            "train_only = commands(parser)\n"
            f"import importlib\nfor name in {names!r}:\n    importlib.import_module(name)\nprint('imported')\n"
            "print(json.dumps([heavy, train_only, commands(build_parser()), "
            "sorted(e.name for e in entry_points(group=PLUGIN_GROUP))]))\n")
    return subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=300)


def test_every_module_imports_in_a_fresh_interpreter(fresh_interpreter):
    """Every module, imported one after the other in a new interpreter (the circle test above
    is the static half: with no circle, the order does not matter)."""
    done = fresh_interpreter
    assert "imported" in done.stdout.splitlines(), done.stderr[-3000:]


def test_each_command_parses_with_only_its_own_imports(fresh_interpreter):
    """``logpush train`` builds the built-in commands and ``train`` only (no torch, CasADi or
    rliable imported), and the full parser has exactly the built-ins and one command per
    entry point, named as it (the heavy modules counted before every module is imported)."""
    done = fresh_interpreter
    assert done.returncode == 0, done.stderr[-3000:]
    heavy, train_only, every, plugins = json.loads(done.stdout.splitlines()[-1])
    builtins = ["animate", "forcefield", "simulate"]
    assert heavy == [] and train_only == sorted(builtins + ["train"]) and every == sorted(builtins + plugins)


def test_the_flat_agents_modules_are_gone():
    moved = ("compare_plots", "suites", "evaluate", "statistics", "plots", "demos", "datasets", "lerobot_export",
             "imitation", "dagger", "vec_env", "hyperparams", "train", "sweep", "callbacks", "curriculum", "policy",
             "pixel_encoder", "teacher", "student_training", "pose_reader", "keypoint_reader")
    assert not [m for m in moved if (ROOT / "agents" / f"{m}.py").exists()]


@pytest.mark.parametrize("argv, named", [
    (["mission", "--tasks", "0"], "tasks must be >= 1, got 0"),
    (["train", "--algo", "dqn", "--out", "unused"], "invalid choice: 'dqn'"),
    (["train", "--algo", "shac", "--env", "logpush_env/PushBox-v0", "--out", "unused"], "--algo shac needs --timesteps"),
    (["evaluate", "--model", "no/such/dir"], "no/such/dir"),
])
def test_bad_input_on_the_command_line_is_one_line_naming_it(cli_error, argv, named):
    assert named in cli_error(argv)
