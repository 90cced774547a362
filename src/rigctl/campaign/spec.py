"""A campaign file: any list of manoeuvre × scenario × controller × seed, in YAML (``rigctl campaign FILE``).

Two ways to list the runs, which may be combined — the product of lists, and runs one by one::

    name: wet-rail-regression          # optional; names the default results file
    manoeuvres: [paper-50kmh-12t, manoeuvres/my-brake.yaml]
    scenarios: [dry, wet]              # default: dry rail
    controllers: [default, wsp, mypkg.ctl:Mine]   # default: each manoeuvre's own
    seeds: [0, 1, 2]                   # default: [0]
    runs:                              # more, one by one (any field but manoeuvre may be left out)
      - {manoeuvre: paper-100kmh-12t, scenario: very-low, controller: adhesion-wheelref, seed: 7}

Manoeuvres and scenarios are names (as ``rigctl run`` takes them: the rig folder's, then the shipped ones)
or paths, relative paths first against the campaign file's folder. Controllers are any spec
``antiskid.controller`` accepts (built-in name, entry point, ``package.module:Class``, controller YAML);
``external`` is refused: a campaign's runs are lockstep runs on the simulated plant, with no WSP ECU on
their bus. Everything is checked before the first run starts, and an error names the file, the field and
the rule (exit 2).

Why not the bench's cells: a bench cell is a fixed matrix point (μ0 × V0 × load); a campaign is what a team
keeps in its own repository — its manoeuvres, its scenarios, its controllers, the seeds it wants.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from pydantic import Field

from rigctl.base.errors import ConfigError
from rigctl.base.paths import MANOEUVRES, SCENARIOS, resolve_named
from rigctl.base.yamlio import StrictModel, load_yaml
from rigctl.campaign.campaign import RunJob, run_jobs

MAX_JOBS = 100_000
"""The most runs one campaign file may stand for (a typo in a product must not queue a million runs)."""


class CampaignRunSpec(StrictModel):
    manoeuvre: str = Field(min_length=1)
    scenario: str | None = None
    controller: str | None = None
    seed: int = Field(0, ge=0)


class CampaignSpec(StrictModel):
    name: str | None = Field(None, min_length=1, pattern=r"^[A-Za-z0-9._-]+$")
    manoeuvres: list[str] = Field(default_factory=list)
    scenarios: list[str | None] = Field(default_factory=lambda: list[str | None]([None]))
    controllers: list[str | None] = Field(default_factory=lambda: list[str | None]([None]))
    seeds: list[int] = Field(default_factory=lambda: [0])
    runs: list[CampaignRunSpec] = Field(default_factory=list)


@dataclass(frozen=True)
class Campaign:
    name: str
    path: Path
    jobs: list[RunJob]


def _resolve(kind: str, text: str, base: Path, where: str) -> str:
    """A manoeuvre or scenario by name or path (relative paths against the campaign file's folder first)."""
    p = Path(text)
    if not p.is_absolute() and (base / p).is_file():
        return str((base / p).resolve())
    try:
        return str(resolve_named(kind, text).resolve())
    except ConfigError as exc:
        raise ConfigError(f"{where}: {exc}") from None


def load_campaign(path: str | Path) -> Campaign:
    """Read, validate and expand a campaign file into its runs (checked: every file loads, every controller
    resolves, no run twice)."""
    from rigctl.antiskid import EXTERNAL, check_controller
    from rigctl.control.manoeuvre import load_manoeuvre
    from rigctl.sim.scenario import load_scenario

    src = Path(path)
    spec = load_yaml(CampaignSpec, src)
    base = src.resolve().parent
    where = str(src)
    if not spec.manoeuvres and not spec.runs:
        raise ConfigError(f"{where}: manoeuvres: a campaign needs at least one manoeuvre (or runs)")
    if not spec.manoeuvres:
        for field in ("scenarios", "controllers", "seeds"):
            if field in spec.model_fields_set:
                raise ConfigError(f"{where}: {field}: given without manoeuvres (it multiplies only those)")
    for i, s in enumerate(spec.seeds):
        if s < 0:
            raise ConfigError(f"{where}: seeds.{i}: must be ≥ 0 (got {s})")
    n = len(spec.manoeuvres) * len(spec.scenarios) * len(spec.controllers) * len(spec.seeds) + len(spec.runs)
    if n > MAX_JOBS:
        raise ConfigError(f"{where}: <root>: {n} runs; at most {MAX_JOBS} in one campaign file")

    manoeuvres = {}  # path → the manoeuvre's own controller
    scenarios = set()
    controllers = set()

    def manoeuvre(text: str, at: str) -> str:
        p = _resolve(MANOEUVRES, text, base, at)
        if p not in manoeuvres:
            m = load_manoeuvre(p)  # its own errors name its file
            manoeuvres[p] = m.antiskid.controller if m.antiskid.enabled else "none"
        return p

    def scenario(text: str | None, at: str) -> str | None:
        if text is None:
            return None
        p = _resolve(SCENARIOS, text, base, at)
        if p not in scenarios:
            load_scenario(p)
            scenarios.add(p)
        return p

    def controller(text: str | None, at: str) -> str | None:
        if text is not None and text not in controllers:
            if text == EXTERNAL:
                raise ConfigError(
                    f"{at}: 'external' needs a WSP ECU on the bus; a campaign's runs are lockstep runs on "
                    "the simulated plant without one (run it with rigctl run --backend can)"
                )
            check_controller(text, source=f"{at}:")
            controllers.add(text)
        return text

    ms = [manoeuvre(t, f"{where}: manoeuvres.{i}") for i, t in enumerate(spec.manoeuvres)]
    scs = [scenario(t, f"{where}: scenarios.{i}") for i, t in enumerate(spec.scenarios)]
    ks = [controller(t, f"{where}: controllers.{i}") for i, t in enumerate(spec.controllers)]
    jobs = run_jobs(ms, scs, ks, spec.seeds) if ms else []
    for i, r in enumerate(spec.runs):
        at = f"{where}: runs.{i}"
        jobs.append(
            RunJob(
                manoeuvre(r.manoeuvre, f"{at}.manoeuvre"),
                scenario(r.scenario, f"{at}.scenario"),
                controller(r.controller, f"{at}.controller"),
                r.seed,
            )
        )
    for j in jobs:
        if j.controller is None and manoeuvres[j.manoeuvre] == EXTERNAL:
            raise ConfigError(
                f"{where}: manoeuvres: {j.manoeuvre} runs the 'external' controller (a WSP ECU on the bus), "
                "which a campaign's lockstep runs do not have: give controllers"
            )
    seen: dict[str, int] = {}
    for i, j in enumerate(jobs):
        if j.key in seen:
            raise ConfigError(f"{where}: runs: run {i + 1} is run {seen[j.key] + 1} again ({j.key})")
        seen[j.key] = i
    return Campaign(spec.name or src.stem, src, jobs)
