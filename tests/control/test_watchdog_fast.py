"""The watchdog's hot-path shortcuts (issue 16, fourth pass) change no verdict: this tree's
``rigctl.control.watchdog`` against the module as it was before them (``watchdog_reference.py``, verbatim).

* the valve envelope's bank at rest (every lag exactly at the target: the step is skipped) and its lag
  fractions kept by Δt — the bank, its recorded ranges and every ``bounds`` equal to the reference's, bit for
  bit, on fuzzed command histories with holds, steps, dithering, NaN, jittered and repeated times;
* the whole watchdog, call for call (Trip text included, and ``p_expected_bar``, ``wheel_lock_s``,
  ``force_frozen_frames``), over fault-campaign cells on the full stack: the valve's faults (the envelope, the
  rate check, the force/pressure cross-check), a frozen encoder, an unknown-ID flood (the flood window's
  running sum) and the e-stop.
"""

from __future__ import annotations

import math
import random
from types import SimpleNamespace
from typing import Any, ClassVar

import pytest
import watchdog_reference as ref

from rigctl.base.build import compiled_modules
from rigctl.campaign import faults
from rigctl.control import loop as loop_mod
from rigctl.control import watchdog as new


def _history(seed: int, n: int) -> list[tuple[float, float]]:
    """(t, set-point) pairs: holds (at vent, at an exact value, at the top), steps, dithering, NaN and
    below-range set-points; times a cycle apart with float jitter, sometimes repeated or a stall."""
    rnd = random.Random(seed)
    out: list[tuple[float, float]] = []
    k = 0
    t = 0.0
    while len(out) < n:
        kind = rnd.choice(("vent", "hold", "top", "step", "dither", "odd"))
        length = rnd.randint(5, 400)
        p = rnd.choice((0.0, 1.0, 8.0, 9.5, rnd.uniform(1.0, 8.0)))
        for i in range(length):
            if kind == "vent":
                c = 0.0
            elif kind == "dither":
                c = rnd.choice((0.0, 1.0))
            elif kind == "odd":
                c = rnd.choice((math.nan, 0.4, -1.0, math.inf, p))
            elif kind == "step" and i == length // 2:
                p = rnd.uniform(0.0, 8.0)
                c = p
            else:
                c = 8.0 if kind == "top" else p
            r = rnd.random()
            if r < 0.02:
                pass  # the same time again
            elif r < 0.03:
                k += rnd.randint(2, 50)  # a stall
                t = k * 0.001
            else:
                k += 1
                t = k * 0.001 if rnd.random() < 0.7 else t + 0.001  # the two ways a clock gets there
            out.append((t, c))
    return out[:n]


@pytest.mark.parametrize("tau_s", [0.05, 0.0])
@pytest.mark.parametrize("seed", range(6))
def test_envelope_equals_the_reference(seed: int, tau_s: float) -> None:
    rnd = random.Random(100 + seed)
    fast = new._ValveEnvelope(tau_s, 0.015, 1.0, 8.0, 0.001)
    plain = ref._ValveEnvelope(tau_s, 0.015, 1.0, 8.0, 0.001)
    rests = 0
    wakes = 0
    for t, c in _history(seed, 6000):
        was = fast.rest
        slack = rnd.choice((0.001, 0.0005, 0.0))
        assert fast.bounds(t, slack) == plain.bounds(t, slack)
        fast.note_command(t, c)
        plain.note_command(t, c)
        assert fast.y == plain.y
        assert fast.target == plain.target or (math.isnan(fast.target) and math.isnan(plain.target))
        assert fast.pending[-1] == plain.pending[-1]
        rests += fast.rest and not was
        wakes += was and not fast.rest
    assert list(fast.pending) == list(plain.pending)
    assert fast.rest or wakes > 0  # the shortcut was left (a new target) …
    if tau_s == 0.0:
        assert rests > 10  # … and taken again (an ideal valve reaches every target at once)


@pytest.mark.parametrize("seed", range(4))
def test_force_pressure_cross_check_equals_the_reference(seed: int) -> None:
    """Brake forces right around what the pressure allows (the hot path's bound and the full one, with the
    pressure ahead of the reading or not): the same trips, word for word."""
    rnd = random.Random(seed)
    params = new.WatchdogParams(overspeed_mps=50.0, brake_force_per_bar_n=60.0, force_noise_margin_n=20.0)
    fast, plain = new.Watchdog(params), ref.Watchdog(params)
    p_bar, frames, trips = 0.0, 0, 0
    for k in range(4000):
        t = k * 0.001
        cmd = rnd.choice((0.0, 3.0, 8.0)) if k % 200 == 0 else None
        if cmd is not None:
            target = cmd
        elif k == 0:
            target = 0.0
        if k % 2 == 0:
            frames += 1
            p_bar += (target - p_bar) * 0.05 + rnd.gauss(0.0, 0.01)
        force = 60.0 * max(p_bar, 0.0) + rnd.uniform(-40.0, 60.0)
        safety = SimpleNamespace(exhaust_open=False, estop=False, stale=rnd.random() < 0.01)
        r = SimpleNamespace(
            valve=SimpleNamespace(pressure_bar=p_bar, frames=frames, stale=False),
            force=SimpleNamespace(force_n=force if rnd.random() > 0.01 else math.nan),
            safety=safety,
        )
        for wd in (fast, plain):
            wd.note_command(t, target)
        a = fast._valve_checks(r, t)
        b = plain._valve_checks(r, t)
        assert a == b and (a is None or a.text == b.text)
        trips += a is not None
        assert fast._tracking(r, t) == plain._tracking(r, t)
        assert fast.p_expected_bar == plain.p_expected_bar
    assert trips > 20


class _Shadow:
    """This tree's watchdog (whose results the loop acts on) and the reference, fed the same calls."""

    mismatches: ClassVar[list[str]] = []
    calls: ClassVar[int] = 0
    trips: ClassVar[int] = 0
    diverged: ClassVar[bool] = False

    def __init__(self, p: Any) -> None:
        self.new = new.Watchdog(p)
        self.old = ref.Watchdog(p)

    def _both(self, name: str, *args: Any, **kwargs: Any) -> Any:
        a = getattr(self.new, name)(*args, **kwargs)
        cls = type(self)
        if kwargs.pop("skip", None) or cls.diverged:
            # the safe state's calls pass the sources already reported (``skip``, which the reference does not
            # know): from there on the two differ on purpose, so the comparison ends at the first such call
            cls.diverged = True
            return a
        b = getattr(self.old, name)(*args, **kwargs)
        cls.calls += 1
        cls.trips += a is not None
        same = a == b and (a is None or a.text == b.text)
        for attr in ("p_expected_bar", "wheel_lock_s", "force_frozen_frames"):
            x, y = getattr(self.new, attr), getattr(self.old, attr)
            same = same and (x == y or (x != x and y != y))
        if not same and len(cls.mismatches) < 5:
            cls.mismatches.append(f"{name}{args[1:2]}: {a!r} != {b!r}")
        return a

    def always(self, *a: Any, **k: Any) -> Any:
        return self._both("always", *a, **k)

    def loop_late(self, *a: Any, **k: Any) -> Any:
        return self._both("loop_late", *a, **k)

    def armed(self, *a: Any, **k: Any) -> Any:
        return self._both("armed", *a, **k)

    def note_command(self, *a: Any, **k: Any) -> Any:
        return self._both("note_command", *a, **k)

    def set_force_noise(self, *a: Any, **k: Any) -> Any:
        return self._both("set_force_noise", *a, **k)


def _run_shadowed(
    cls: type[_Shadow], kind: str, target: str | None, phase: str, monkeypatch: pytest.MonkeyPatch
) -> Any:
    """One fault cell (μ0 0.07) with the loop's watchdog replaced by ``cls``, its counts fresh."""
    if "rigctl.control.loop" in compiled_modules():
        pytest.skip("the compiled loop binds its Watchdog class at build time: no shadow can be put in")
    monkeypatch.setattr(loop_mod, "Watchdog", cls)
    monkeypatch.setattr(cls, "mismatches", [])
    monkeypatch.setattr(cls, "calls", 0)
    monkeypatch.setattr(cls, "trips", 0)
    monkeypatch.setattr(cls, "diverged", False)
    return faults.run_cell(faults.CampaignCell(faults.single_case(kind, target), phase, 0.07))


@pytest.mark.parametrize(
    ("kind", "target", "phase"),
    [
        ("stuck_valve", None, "brake"),
        ("slow_valve", None, "brake"),
        ("spike", "valve", "brake"),
        ("spike", "force_beam", "brake"),
        ("frozen_value", "roller_encoder", "spinup"),
        ("unknown_id_flood", None, "coast"),
        ("estop", None, "release"),
    ],
)
def test_watchdog_equals_the_reference_in_fault_cells(
    kind: str, target: str | None, phase: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    res = _run_shadowed(_Shadow, kind, target, phase, monkeypatch)
    assert res.error is None
    assert _Shadow.calls > 2000 and _Shadow.trips > 0  # the cell ran to its trip, compared call for call
    assert _Shadow.mismatches == []


class _Twin(_Shadow):
    """This tree's watchdog beside a twin called with a ``skip`` that names no source: the safe state's check
    list (every check, the first trip of a source not skipped) then has to find what the hot path's ``or``
    chain finds, call for call — the two lists are kept in the same order by hand."""

    def __init__(self, p: Any) -> None:
        self.new = new.Watchdog(p)
        self.old = new.Watchdog(p)

    def _both(self, name: str, *args: Any, **kwargs: Any) -> Any:
        a = getattr(self.new, name)(*args, **kwargs)
        cls = type(self)
        if kwargs.get("skip") or cls.diverged:
            cls.diverged = True  # the real safe state: from here the loop's skip names real sources
            return a
        if name == "armed":
            kwargs["skip"] = frozenset({"no such source"})
        b = getattr(self.old, name)(*args, **kwargs)
        cls.calls += 1
        cls.trips += a is not None
        if not (a == b and (a is None or a.text == b.text)) and len(cls.mismatches) < 5:
            cls.mismatches.append(f"{name}{args[1:2]}: {a!r} != {b!r}")
        if a is not None and name == "armed":
            cls.diverged = True  # after a trip the hot path stops early and the list does not: states part
        return a


@pytest.mark.parametrize(
    ("kind", "target", "phase"),
    [
        ("slow_valve", None, "brake"),  # the tracking envelope, the last of the list
        ("spike", "force_beam", "brake"),
        ("frozen_value", "roller_encoder", "spinup"),
        ("frozen_value", "drive", "brake"),
    ],
)
def test_the_safe_states_check_list_is_the_hot_paths(
    kind: str, target: str | None, phase: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    res = _run_shadowed(_Twin, kind, target, phase, monkeypatch)
    assert res.error is None
    assert _Twin.calls > 1000 and _Twin.trips == 1  # ran to its first trip, compared call for call
    assert _Twin.mismatches == []
