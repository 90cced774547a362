"""Controllers from outside rigctl: entry points, ``package.module:Class``, controller YAML files, and the
parameters each controller's own schema validates (rigctl.antiskid's loader).

The acceptance test installs ``examples/antiskid-plugin`` (its own pyproject) with ``pip install --target``
into a temporary folder and runs its controller by entry-point name in ``rigctl run`` and in
``rigctl bench antiskid`` as subprocesses, with rigctl unchanged.
"""

from __future__ import annotations

import dataclasses
import json
import os
import shutil
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest
from pydantic import BaseModel

import rigctl
from rigctl.antiskid import ControllerContext, ControllerOutput, available_controllers, get_controller
from rigctl.base.errors import ConfigError
from rigctl.base.state import RigState
from rigctl.control.manoeuvre import load_manoeuvre

REPO = Path(__file__).resolve().parents[2]
PLUGIN = REPO / "examples" / "antiskid-plugin"
SRC = Path(rigctl.__file__).resolve().parents[1]


def _pip_install_target(project: Path, target: Path) -> None:
    base = [sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--target", str(target), str(project)]
    res = subprocess.run(base, capture_output=True, text=True, timeout=300)
    if res.returncode != 0:  # no index for the build backend: build with the setuptools already installed
        res = subprocess.run([*base, "--no-build-isolation"], capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr


@pytest.fixture(scope="module")
def plugin_env(tmp_path_factory: pytest.TempPathFactory) -> Iterator[dict[str, str]]:
    """An environment in which the example package is installed (and rigctl is this checkout, unchanged)."""
    tmp = tmp_path_factory.mktemp("plugin")
    project = tmp / "antiskid-plugin"
    shutil.copytree(PLUGIN, project)  # building writes build/ and egg-info next to the sources
    site = tmp / "site"
    _pip_install_target(project, site)
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(site), str(SRC)])
    yield env


def _rigctl(env: dict[str, str], *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "rigctl", *args],
        capture_output=True,
        text=True,
        env=env,
        cwd=REPO,
        timeout=600,
    )


def test_installed_package_controller_runs_in_rigctl_run(plugin_env: dict[str, str]) -> None:
    res = _rigctl(
        plugin_env, "run", str(PLUGIN / "creep-band-100kmh.yaml"), "--clock", "lockstep", "--json", "--no-log"
    )
    assert res.returncode == 0, res.stderr
    s = json.loads(res.stdout)
    assert s["result"] == "ok" and s["controller"] == "example-creep-band"
    assert s["s_stop_m"] > 0 and s["interlocks"]["clamped_high"] == 0


def test_installed_package_controller_runs_in_the_bench(plugin_env: dict[str, str]) -> None:
    tuned = str(PLUGIN / "creep-band-tuned.yaml")
    res = _rigctl(
        plugin_env,
        *("bench", "antiskid", "--plant", "stack", "--jobs", "1", "--json"),
        *("--controllers", f"example-creep-band,{tuned}", "--cells", "mu0.4 50km/h 12t"),
    )
    assert res.returncode == 0, res.stderr  # `default` not benched: the exit code is the bench's own
    rows = json.loads(res.stdout)["results"]
    assert [r["controller"] for r in rows] == ["example-creep-band", tuned]
    assert all(r["stopped"] and r["ratio"] > 1.0 for r in rows)
    assert rows[0]["ratio"] != rows[1]["ratio"]  # the YAML file's parameters reached the controller


def test_unknown_name_lists_every_controller_with_its_origin(plugin_env: dict[str, str]) -> None:
    res = _rigctl(plugin_env, "bench", "antiskid", "--controllers", "nope")
    assert res.returncode == 2
    err = res.stderr
    assert "unknown anti-skid controller 'nope'" in err
    assert "wsp" in err and "rigctl built-in" in err
    assert "example-creep-band" in err
    assert "entry point of rigctl-example-antiskid 0.1.0 (rigctl_example_antiskid:CreepBand)" in err


def test_bad_parameter_in_a_manoeuvre_names_the_file_and_field(
    plugin_env: dict[str, str], tmp_path: Path
) -> None:
    m = tmp_path / "bad.yaml"
    m.write_text(
        "v0_kmh: 50\naxle_load_t: 12\nantiskid:\n  enabled: true\n  controller: example-creep-band\n"
        "  params:\n    target_creepage: -1\n"
    )
    res = _rigctl(plugin_env, "run", str(m), "--clock", "lockstep", "--json", "--no-log")
    assert res.returncode == 2
    assert f"{m}: antiskid.params: target_creepage: Input should be greater than 0" in res.stderr


# ---------------------------------------------------------------- in-process: the loader's rules


@pytest.fixture
def plugin_on_path(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.syspath_prepend(str(PLUGIN / "src"))


def _state(creepage: float = 0.0) -> RigState:
    return RigState(
        t_s=0.0,
        dt_s=0.001,
        wheel_speed_mps=10.0 * (1 - creepage),
        roller_speed_mps=10.0,
        wheel_accel_mps2=0.0,
        roller_accel_mps2=0.0,
        creepage=creepage,
        slide_velocity_mps=10.0 * creepage,
        brake_force_n=0.0,
        brake_torque_nm=0.0,
        pressure_bar=0.0,
        pressure_cmd_bar=0.0,
        adhesion_force_n=0.0,
        distance_m=0.0,
        valid=True,
    )


CTX = ControllerContext(
    wheel_radius_m=0.1, wheel_inertia_kgm2=0.5, braking_radius_m=0.08, pad_mu=0.35, mass_kg=480.0
)


@pytest.mark.usefixtures("plugin_on_path")
def test_import_path_with_pydantic_params() -> None:
    c = get_controller("rigctl_example_antiskid:CreepBand", {"target_creepage": 0.02})
    assert c.name == "example-creep-band"
    assert c.params.target_creepage == 0.02  # type: ignore[attr-defined]
    c.reset(CTX)
    assert 0.0 <= c.update(_state(0.05), 8.0).pressure_cmd_bar < 8.0
    with pytest.raises(ConfigError, match=r"M.yaml: antiskid.params: nope: unknown field"):
        get_controller("rigctl_example_antiskid:CreepBand", {"nope": 1}, source="M.yaml: antiskid")


def test_builtin_params_replace_the_dataclass_defaults() -> None:
    c = get_controller("wsp-wheelref", {"hold_slip": 0.02})
    assert c.params.hold_slip == 0.02 and c.params.reference == "wheel"  # type: ignore[attr-defined]
    with pytest.raises(
        ConfigError, match=r"antiskid.params.holdslip: unknown parameter \(one of: .*hold_slip"
    ):
        get_controller("wsp", {"holdslip": 0.02}, source="antiskid")
    with pytest.raises(ConfigError, match="takes no parameters"):
        get_controller("none", {"x": 1})


@dataclasses.dataclass(frozen=True)
class _GainParams:
    gain: float = 0.5


class DataclassController:
    """A controller whose schema is a dataclass (the other kind the loader accepts)."""

    Params = _GainParams

    def __init__(self, params: _GainParams) -> None:
        self.params = params
        self.name = "half"

    def reset(self, ctx: ControllerContext) -> None:
        pass

    def update(self, state: RigState, demand_bar: float) -> ControllerOutput:
        return ControllerOutput(self.params.gain * demand_bar, active=True)


class NotAController:
    name = "half-done"

    def reset(self, ctx: ControllerContext) -> None:
        pass


class _PydanticP(BaseModel):
    level: int


def test_dataclass_params_are_type_checked() -> None:
    spec = f"{__name__}:DataclassController"
    assert get_controller(spec, {"gain": "0.25"}).update(_state(), 8.0).pressure_cmd_bar == 2.0
    with pytest.raises(ConfigError, match=r"params: gain: Input should be a valid number"):
        get_controller(spec, {"gain": "much"})


def test_not_a_controller_is_a_config_error() -> None:
    with pytest.raises(ConfigError, match="has no update"):
        get_controller(f"{__name__}:NotAController")  # the object exists but is not a controller
    with pytest.raises(ConfigError, match="could not be created"):
        get_controller(f"{__name__}:_PydanticP")  # its constructor fails: bad input, not a crash
    with pytest.raises(ConfigError, match=r"cannot import 'no_such_pkg\.mod'"):
        get_controller("no_such_pkg.mod:Cls")
    with pytest.raises(ConfigError, match="has no 'Missing'"):
        get_controller(f"{__name__}:Missing")


@pytest.mark.usefixtures("plugin_on_path")
def test_controller_yaml_file(tmp_path: Path) -> None:
    f = tmp_path / "tuned.yaml"
    f.write_text("controller: rigctl_example_antiskid:CreepBand\nparams:\n  target_creepage: 0.03\n")
    c = get_controller(str(f))
    assert c.name == "tuned" and c.params.target_creepage == 0.03  # type: ignore[attr-defined]
    f.write_text("controller: wsp\nparms: {}\n")
    with pytest.raises(ConfigError, match=r"tuned.yaml: parms: unknown field"):
        get_controller(str(f))


@pytest.mark.usefixtures("plugin_on_path")
def test_manoeuvre_params_reach_the_controller_and_are_checked_at_load(tmp_path: Path) -> None:
    m = tmp_path / "m.yaml"
    m.write_text(
        "v0_kmh: 50\naxle_load_t: 12\nantiskid:\n  enabled: true\n"
        "  controller: rigctl_example_antiskid:CreepBand\n  params: {reapply_rate_bar_s: 3.0}\n"
    )
    assert load_manoeuvre(m).antiskid.params == {"reapply_rate_bar_s": 3.0}
    m.write_text(m.read_text().replace("3.0", "-3.0"))
    with pytest.raises(ConfigError, match=rf"{m.name}: antiskid.params: reapply_rate_bar_s: Input should be"):
        load_manoeuvre(m)


def test_available_controllers_start_with_the_builtins() -> None:
    names = [(c.name, c.origin) for c in available_controllers()]
    assert ("wsp", "rigctl built-in") in names and names[0][1] == "rigctl built-in"
