"""Anti-skid (wheel slide protection) controllers behind one interface, and their bench.

``get_controller(name)`` returns a fresh controller (call ``reset(ctx)`` before the first ``update``):

* ``none`` — no anti-skid, the demand passes;
* ``wsp`` — service-style wheel slide protection (EN 15595 / UIC 541-05: thresholds, dump/hold/apply);
* ``wsp-wheelref`` — the same with the reference speed estimated from the wheel alone;
* ``adhesion`` — adhesion-force observer and creep-force peak tracking (see ``adhesion.py``);
* ``adhesion-wheelref`` — the same without the roller signal (reference speed from the wheel, as a train);
* ``default`` — the best of them on the bench (``docs/antiskid.md``).
"""

from __future__ import annotations

from collections.abc import Callable

from rigctl.antiskid.adhesion import AdhesionParams, AdhesionSeeker
from rigctl.antiskid.base import AntiskidController, ControllerContext, ControllerOutput
from rigctl.antiskid.passthrough import PassThrough
from rigctl.antiskid.wsp import WheelSlideProtection, WspParams
from rigctl.base.errors import ConfigError

DEFAULT_CONTROLLER = "adhesion"

_FACTORIES: dict[str, Callable[[], AntiskidController]] = {
    "none": PassThrough,
    "wsp": WheelSlideProtection,
    "wsp-wheelref": lambda: WheelSlideProtection(WspParams(reference="wheel"), name="wsp-wheelref"),
    "adhesion": AdhesionSeeker,
    "adhesion-wheelref": lambda: AdhesionSeeker(AdhesionParams(reference="wheel"), name="adhesion-wheelref"),
}


def controller_names() -> list[str]:
    """Every name ``get_controller`` accepts, ``default`` included."""
    return [*_FACTORIES, "default"]


def get_controller(name: str) -> AntiskidController:
    """A new controller by registry name; unknown names raise ConfigError listing the valid ones."""
    key = DEFAULT_CONTROLLER if name == "default" else name
    try:
        factory = _FACTORIES[key]
    except KeyError:
        raise ConfigError(
            f"unknown anti-skid controller {name!r} (one of: {', '.join(controller_names())})"
        ) from None
    ctrl = factory()
    if name == "default":
        ctrl.name = "default"
    return ctrl


__all__ = [
    "DEFAULT_CONTROLLER",
    "AntiskidController",
    "ControllerContext",
    "ControllerOutput",
    "controller_names",
    "get_controller",
]
