"""The optional compiled build (``RIGCTL_MYPYC=1``, issue 16) behaves as the pure-Python package does.

Always: the build's module list names real modules, leaves out the ones that cannot be compiled, and the
default build (no variable) compiles nothing and asks for nothing more.

With ``RIGCTL_TEST_MYPYC=1`` (``.ci/run`` sets it for this file; slow: mypyc and gcc take 2–5 min on a 2-core
box): the wheel is built with ``RIGCTL_MYPYC=1`` and installed in a venv beside this interpreter's packages,
every listed module loads compiled there, and whole lockstep runs — a dry stop, anti-skid on a low-adhesion
patch, a sensor dropout into the safe state, a stuck valve, the numba stepper — give the same summary and the
same MCAP payloads, topic by topic, as the pure-Python tree (``PYTHONPATH=src``). ``RIGCTL_TEST_MYPYC_PYTHON=EXE``
uses an interpreter that already has the compiled build instead of building one.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from rigctl.base import build
from rigctl.runlog.reader import topic_digests

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src"

NOT_COMPILED = ("rigctl.base.trips", "rigctl.runlog.child", "rigctl.antiskid.adhesion")
"""Left out on purpose (``rigctl/base/build.py`` says why): must never creep into the list."""

RUNS: dict[str, tuple[str, ...]] = {
    "dry-150": ("paper-150kmh-12t",),
    "low-adhesion": ("paper-100kmh-12t", "--scenario", "low-adhesion-patch"),
    "dropout": ("paper-50kmh-12t", "--scenario", "fault-sensor-dropout-wheel"),
    "stuck-valve": ("paper-50kmh-12t", "--scenario", "fault-stuck-valve"),
}

VOLATILE_SUMMARY = ("log",)
"""Summary keys that differ between any two runs (the log's file name holds the wall-clock start)."""


def _clean_env(**extra: str) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if not k.startswith("RIGCTL_") and k != "PYTHONPATH"}
    env.update(extra)
    return env


def test_module_list_names_real_modules_and_none_left_out_on_purpose() -> None:
    assert len(set(build.MYPYC_MODULES)) == len(build.MYPYC_MODULES)
    for name in build.MYPYC_MODULES:
        assert (SRC / (name.replace(".", "/") + ".py")).is_file(), name
    assert not set(NOT_COMPILED) & set(build.MYPYC_MODULES)
    # the hot path is in it: the loop, the drivers' read, the plant's frames, the log's feeder
    for name in (
        "rigctl.control.loop",
        "rigctl.drivers.hardware",
        "rigctl.sim.plant",
        "rigctl.runlog.writer",
    ):
        assert name in build.MYPYC_MODULES


def test_this_tree_is_pure_python_and_says_so() -> None:
    out = subprocess.run(
        [
            sys.executable,
            "-c",
            "from rigctl.base.build import compiled_modules as c; from rigctl.runlog.writer import"
            " versions_metadata as v; print(len(c()), v()['rigctl_build'])",
        ],
        env=_clean_env(PYTHONPATH=str(SRC)),
        capture_output=True,
        text=True,
        check=True,
    )
    assert out.stdout.strip() == "0 python"  # the log's `versions` record says which build wrote it


def _setup_view(env: dict[str, str], command: str) -> dict[str, Any]:
    """What setup.py hands to ``setup()`` for one setuptools ``command`` (``setup`` itself replaced)."""
    code = (
        "import json, runpy, sys, setuptools\n"
        f"sys.argv = ['setup.py', {command!r}]\n"
        "setuptools.setup = lambda **kw: print(json.dumps("
        "{'ext': len(kw['ext_modules']), 'requires': kw['setup_requires']}))\n"
        "runpy.run_path('setup.py')\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        check=True,
        timeout=120,
    )
    return dict(json.loads(out.stdout.strip().splitlines()[-1]))


def test_default_build_compiles_nothing_and_requires_nothing_more() -> None:
    assert _setup_view(_clean_env(), "bdist_wheel") == {"ext": 0, "requires": []}
    # asked for the build requirements, RIGCTL_MYPYC=1 names mypy and rigctl's own dependencies (the same
    # types as `python -m mypy` sees), and compiles nothing yet
    view = _setup_view(_clean_env(RIGCTL_MYPYC="1"), "egg_info")
    assert view["ext"] == 0
    assert any(r.startswith("mypy") for r in view["requires"])
    assert any(r.startswith("numpy") for r in view["requires"])
    assert any(r.startswith("pydantic") for r in view["requires"])


# ------------------------------------------------------------------ the compiled build itself (slow, opt-in)

needs_build = pytest.mark.skipif(
    os.environ.get("RIGCTL_TEST_MYPYC") != "1" and not os.environ.get("RIGCTL_TEST_MYPYC_PYTHON"),
    reason="builds rigctl with mypyc (2-5 min): RIGCTL_TEST_MYPYC=1 (or RIGCTL_TEST_MYPYC_PYTHON=EXE)",
)


@pytest.fixture(scope="module")
def compiled_python(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """An interpreter whose rigctl is the compiled build of this checkout."""
    given = os.environ.get("RIGCTL_TEST_MYPYC_PYTHON")
    if given:
        return Path(given)
    tmp = tmp_path_factory.mktemp("mypyc")
    wheel_dir = tmp / "wheel"
    res = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "-w", str(wheel_dir), str(ROOT)],
        env=_clean_env(RIGCTL_MYPYC="1"),
        capture_output=True,
        text=True,
        timeout=1800,
    )
    assert res.returncode == 0, res.stderr[-4000:]
    wheel = next(wheel_dir.glob("rigctl-*.whl"))
    assert "-cp" in wheel.name and "none-any" not in wheel.name  # a platform wheel: extensions inside
    venv = tmp / "venv"
    subprocess.run(
        [sys.executable, "-m", "venv", "--system-site-packages", str(venv)], check=True, timeout=300
    )
    subprocess.run(
        [str(venv / "bin" / "pip"), "install", "-q", "--no-deps", "--force-reinstall", str(wheel)],
        check=True,
        capture_output=True,
        timeout=600,
        env=_clean_env(),
    )
    return venv / "bin" / "python"


@needs_build
def test_every_listed_module_loads_compiled(compiled_python: Path, tmp_path: Path) -> None:
    code = (
        "import json; from rigctl.base.build import compiled_modules;"
        " from rigctl.runlog.writer import versions_metadata;"
        " print(json.dumps([compiled_modules(), versions_metadata()['rigctl_build']]))"
    )
    out = subprocess.run(
        [str(compiled_python), "-c", code],
        cwd=tmp_path,
        env=_clean_env(),
        capture_output=True,
        text=True,
        check=True,
    )
    modules, label = json.loads(out.stdout)
    assert tuple(modules) == build.MYPYC_MODULES
    assert label == f"mypyc ({len(build.MYPYC_MODULES)} modules)"


def _start(
    python: Path, pure: bool, args: tuple[str, ...], log_dir: Path, **env: str
) -> subprocess.Popen[str]:
    log_dir.mkdir(parents=True)
    # files, not pipes: neither of two processes run side by side can block on a full pipe (the child keeps
    # its own copies of the descriptors; the parent's close with the ``with``)
    with (log_dir / "stdout.txt").open("w") as out, (log_dir / "stderr.txt").open("w") as err:
        return subprocess.Popen(
            [
                str(python),
                "-m",
                "rigctl",
                "run",
                *args,
                "--clock",
                "lockstep",
                "--json",
                "--log-dir",
                str(log_dir),
            ],
            cwd=log_dir,
            env=_clean_env(**({"PYTHONPATH": str(SRC)} if pure else {}), **env),
            stdout=out,
            stderr=err,
            text=True,
        )


def _finish(proc: subprocess.Popen[str], log_dir: Path) -> dict[str, Any]:
    try:
        proc.wait(timeout=900)
    except subprocess.TimeoutExpired:
        proc.kill()
        raise
    assert proc.returncode in (0, 1), (log_dir / "stderr.txt").read_text()[-4000:]
    return dict(json.loads((log_dir / "stdout.txt").read_text()))


def _run_both(
    compiled: Path, args: tuple[str, ...], tmp_path: Path, **env: str
) -> tuple[dict[str, Any], dict[str, Any]]:
    """The pure-Python and the compiled run of ``args`` side by side (two processes: on a 2-core CI box
    the pair takes the longer one's time, not the sum; lockstep runs do not depend on the machine's speed)."""
    pure = _start(Path(sys.executable), True, args, tmp_path / "pure", **env)
    comp = _start(compiled, False, args, tmp_path / "compiled", **env)
    try:
        return _finish(pure, tmp_path / "pure"), _finish(comp, tmp_path / "compiled")
    finally:
        for proc in (pure, comp):
            if proc.poll() is None:
                proc.kill()
                proc.wait()


@needs_build
@pytest.mark.parametrize("name", sorted(RUNS))
def test_compiled_run_equals_the_pure_python_run(compiled_python: Path, tmp_path: Path, name: str) -> None:
    pure, comp = _run_both(compiled_python, RUNS[name], tmp_path)
    assert pure["result"] == ("ok" if name in ("dry-150", "low-adhesion") else "fault")
    assert {k: v for k, v in comp.items() if k not in VOLATILE_SUMMARY} == {
        k: v for k, v in pure.items() if k not in VOLATILE_SUMMARY
    }
    pure_topics, comp_topics = topic_digests(Path(pure["log"])), topic_digests(Path(comp["log"]))
    assert {"/can/frames", "/rig/state", "/sim/truth", "/events"} <= set(pure_topics)
    assert comp_topics == pure_topics


@needs_build
def test_compiled_run_with_the_numba_stepper_equals_the_pure_python_run(
    compiled_python: Path, tmp_path: Path
) -> None:
    pytest.importorskip("numba")
    args = ("paper-100kmh-12t",)
    pure, comp = _run_both(compiled_python, args, tmp_path, RIGCTL_COMPILED_STEPPER="1")
    assert pure["result"] == "ok"
    assert {k: v for k, v in comp.items() if k not in VOLATILE_SUMMARY} == {
        k: v for k, v in pure.items() if k not in VOLATILE_SUMMARY
    }
    assert topic_digests(Path(comp["log"])) == topic_digests(Path(pure["log"]))
