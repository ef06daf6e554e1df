"""The package ships `py.typed`, so its users' type checkers read its
annotations and its stubs of the native module (`r4/_r4.pyi`): mypy checks
the pure-Python side, and mypy's stubtest checks the stubs against the
installed, compiled module (every class, function, parameter and default),
as the header drift check does for the C ABI."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
CONFIG = ROOT / "python" / "pyproject.toml"
#: stubtest of the native module against the `r4` importable from its cwd.
STUBTEST = ["mypy.stubtest", "r4._r4", "--mypy-config-file", str(CONFIG), "--ignore-disjoint-bases"]


def mypy(args: list, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", *args], cwd=cwd, capture_output=True, text=True)


def test_the_package_type_checks(tmp_path):
    r = mypy(["mypy", "--config-file", str(CONFIG), "--cache-dir", str(tmp_path / "cache")], ROOT / "python")
    assert r.returncode == 0, r.stdout + r.stderr


def test_the_stubs_match_the_compiled_module(tmp_path):
    # Run outside the source tree, so that `r4` is the installed wheel (its
    # compiled module and the stubs it ships).
    r = mypy(STUBTEST, tmp_path)
    assert r.returncode == 0, r.stdout + r.stderr


def test_stubtest_would_catch_drift(tmp_path):
    """The check is not vacuous: a stub missing a parameter the module has
    fails it."""
    import r4

    pkg = tmp_path / "r4"
    pkg.mkdir()
    so = next(Path(r4.__file__).parent.glob("_r4*.so"))
    (pkg / so.name).symlink_to(so)
    (pkg / "__init__.py").write_text("")
    stub = (Path(r4.__file__).parent / "_r4.pyi").read_text()
    broken = stub.replace("def tau_b(", "def tau_b_renamed(", 1)
    assert broken != stub
    (pkg / "_r4.pyi").write_text(broken)
    r = mypy(STUBTEST, tmp_path)
    assert r.returncode != 0 and "tau_b" in r.stdout, r.stdout + r.stderr


def _stub_keys(*classes: str) -> set:
    """The keys of the stub's TypedDicts `classes` (with the bases they name)."""
    import ast

    import r4

    tree = ast.parse((Path(r4.__file__).parent / "_r4.pyi").read_text())
    found = {n.name: n for n in tree.body if isinstance(n, ast.ClassDef)}
    keys, todo = set(), list(classes)
    while todo:
        c = found[todo.pop()]
        keys |= {s.target.id for s in c.body if isinstance(s, ast.AnnAssign) and isinstance(s.target, ast.Name)}
        todo += [b.id for b in c.bases if isinstance(b, ast.Name) and b.id in found]
    return keys


def _runtime_keys(call) -> set:
    """The options the module lists when given an unknown one."""
    import pytest

    with pytest.raises(TypeError, match="unknown option") as e:
        call()
    return {k.strip() for k in str(e.value).split("the options are:")[1].split(",")}


def test_the_typed_keywords_are_the_ones_the_module_takes():
    import numpy as np

    import r4

    ds = r4.Dataset(np.zeros((4, 5, 3), np.float32), None, [0, 1, 0, 1])
    assert _stub_keys("TrainOptions") == _runtime_keys(lambda: r4.train(ds, no_such_option=1))
    assert _stub_keys("OnlineOptions") == _runtime_keys(lambda: r4.OnlineLearner(3, 1, no_such_option=1))


def test_a_type_checker_catches_a_misspelt_or_mistyped_option(tmp_path):
    user = tmp_path / "user.py"
    user.write_text(
        "import r4\n"
        "ds = r4.Dataset.load('ratings.npz')\n"
        "r4.train(ds, steps=500, l2_choose=[0.01, 0.1], output_activation='linear', eps=None)\n"
        "r4.OnlineLearner(3, 1, segment_len=25, seed=2)\n"
        "r4.train(ds, stpes=500)\n"
        "r4.train(ds, steps='500')\n"
        "r4.OnlineLearner(3, 1, l2_choose=[0.1])\n"
        "opts: r4.TrainOptions = {'steps': 100, 'loss': 'bt'}\n"
        "r4.train(ds, **opts)\n"
        "bad: r4.TrainOptions = {'stpes': 100}\n"
    )
    r = mypy(["mypy", "--cache-dir", str(tmp_path / "cache"), str(user)], tmp_path)
    errors = [line for line in r.stdout.splitlines() if ": error:" in line]
    assert [line.split(":")[1] for line in errors] == ["5", "6", "7", "10"], r.stdout + r.stderr
