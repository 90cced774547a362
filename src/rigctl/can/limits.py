"""The rig constants the CAN contract defines, read from ``drivers/rig.dbc``: one home for each, and the
start-up check that the rig configuration agrees with them.

The valve's range is the contract's: ``VALVE_CMD.PressureSetpoint`` is ``[0|8]`` bar and its ``RegulatedMin``
attribute says the valve cannot regulate below 1 bar, so the feasible set of a caliper command is "vent (0)
or 1–8 bar". Every clamp in rigctl (interlocks, the valve driver, the manoeuvre and calibration validators,
the simulated valve controller) uses :data:`VALVE` rather than its own 1.0 and 8.0, so a contract with a
different valve changes them all — and :func:`check_rig_against_dbc` refuses a rig whose configured DBC or
plant model disagrees with it, at start-up, with the file's field named.

The few constants that are rigctl's choice rather than the contract's (how many cycle times make an input
stale, below which pressure the caliper counts as vented) live here too, so that they are not repeated.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from cantools.database.can import Database, Message

from rigctl.base.errors import ConfigError
from rigctl.can.dbc import RIGCTL_NODE, VALVE_CMD, cycle_time_s, load_dbc, start_delay_s

REGULATED_MIN_ATTRIBUTE = "RegulatedMin"
"""Signal attribute (``BA_DEF_ SG_``) giving the lowest value an actuator regulates; below it, it vents."""

DEFAULT_STALE_FACTOR = 2.5
"""An input is stale after this many of its DBC cycle times (``safety.stale_factor``'s default)."""

VENTED_BAR = 0.3
"""Caliper pressure below which the brake counts as released: pre-flight, the end of release, ``rigctl
check`` (``safety.preflight_max_pressure_bar``'s default). Well above the valve sensor's noise (0.01 bar) and
far below the 1 bar the valve can regulate, so a vented caliper reads under it and a regulating one never."""


@dataclass(frozen=True, slots=True)
class ValveRange:
    """What the proportional valve can be told: vent (0), or a set-point in ``[min_regulated_bar, max_bar]``."""

    min_regulated_bar: float
    max_bar: float

    def limit(self, p_bar: float) -> float:
        """The feasible command for ``p_bar``: 0 (vent) below ``min_regulated_bar`` and for NaN, ±inf or
        negative values (a command that is not a number is never taken as "as much as possible"), else at most
        ``max_bar``."""
        if not (self.min_regulated_bar <= p_bar < math.inf):
            return 0.0
        return p_bar if p_bar <= self.max_bar else self.max_bar

    def regulates(self, p_bar: float) -> bool:
        """``p_bar`` is a set-point the valve regulates to (within its range, not vent)."""
        return self.min_regulated_bar <= p_bar <= self.max_bar


def valve_range(db: Database) -> ValveRange:
    """The valve's range from the contract: ``VALVE_CMD.PressureSetpoint``'s maximum and ``RegulatedMin``."""
    sig = db.get_message_by_name(VALVE_CMD).get_signal_by_name("PressureSetpoint")
    attrs = sig.dbc.attributes if sig.dbc is not None else {}
    if REGULATED_MIN_ATTRIBUTE not in attrs or sig.maximum is None:
        raise ConfigError(
            f"DBC signal {VALVE_CMD}.PressureSetpoint needs a maximum and a {REGULATED_MIN_ATTRIBUTE} attribute"
        )
    lo, hi = float(attrs[REGULATED_MIN_ATTRIBUTE].value), float(sig.maximum)
    if not 0.0 < lo < hi:
        raise ConfigError(
            f"DBC signal {VALVE_CMD}.PressureSetpoint: {REGULATED_MIN_ATTRIBUTE} {lo} not in (0, {hi})"
        )
    return ValveRange(lo, hi)


VALVE = valve_range(load_dbc())
"""The valve range of the shipped contract (``drivers/rig.dbc``): what every clamp and validator uses."""
VALVE_MIN_BAR = VALVE.min_regulated_bar
VALVE_MAX_BAR = VALVE.max_bar


def frames_per_cycle(message: Message, frame_s: float) -> int:
    """The message's cycle time in whole frames of ``frame_s``; a ConfigError if it is not a whole number."""
    period_s = cycle_time_s(message)
    k = round(period_s / frame_s)
    if k < 1 or abs(k * frame_s - period_s) > 1e-9:
        raise ConfigError(
            f"sim.frame_s: {frame_s} s does not divide the {message.cycle_time} ms cycle of {message.name}"
        )
    return k


def start_delay_frames(message: Message, frame_s: float) -> int:
    """The message's start delay (``GenMsgStartDelayTime``) in whole frames of ``frame_s``, below its cycle;
    a ConfigError if it is not a whole number of frames or not shorter than the cycle."""
    delay_s = start_delay_s(message)
    k = round(delay_s / frame_s)
    if k < 0 or abs(k * frame_s - delay_s) > 1e-9:
        raise ConfigError(
            f"sim.frame_s: {frame_s} s does not divide the {delay_s * 1000.0:g} ms start delay of {message.name}"
        )
    _check_start_delay(message)
    return k


def _check_start_delay(message: Message) -> None:
    """A ConfigError unless the message's start delay (``GenMsgStartDelayTime``) is shorter than its cycle."""
    delay_s = start_delay_s(message)
    if not delay_s < cycle_time_s(message):
        raise ConfigError(
            f"DBC message {message.name}: its {delay_s * 1000.0:g} ms start delay (GenMsgStartDelayTime) is not "
            f"shorter than its {message.cycle_time} ms cycle"
        )


def check_rig_against_dbc(
    db: Database,
    *,
    loop_rate_hz: float,
    sim_frame_s: float | None = None,
    plant_valve_bar: tuple[float, float] | None = None,
) -> None:
    """Refuse, at start-up, a rig configuration that contradicts its CAN contract (``db``).

    * ``loop.rate_hz``: the loop sends every RIGCTL command at its DBC cycle time, so its period must not be
      longer than the fastest of them (VALVE_CMD, 1 ms: at least 1000 Hz).
    * ``sim.frame_s`` (when the simulated plant runs): every message the plant's nodes send is published on
      whole model frames, so the frame must divide each of their cycle times.
    * ``plant.valve`` (min/max regulated bar, when given) and the contract's valve range: the same valve.
    * every message's start delay (``GenMsgStartDelayTime``, its phase) shorter than its cycle; for the plant's
      messages also a whole number of model frames.
    * the contract's valve range and the one rigctl's validators were built with (:data:`VALVE`, from the
      shipped DBC): a rig configured with another DBC must not change the valve under them.
    """
    commands = [m for m in db.messages if RIGCTL_NODE in m.senders]
    if commands:
        fastest = min(commands, key=cycle_time_s)
        if not loop_rate_hz * cycle_time_s(fastest) >= 1.0 - 1e-9:
            raise ConfigError(
                f"loop.rate_hz: {loop_rate_hz:g} Hz is slower than the {fastest.cycle_time} ms cycle of "
                f"{fastest.name} in the DBC (rule: at least {1.0 / cycle_time_s(fastest):g} Hz)"
            )
    for m in db.messages:
        _check_start_delay(m)
    if sim_frame_s is not None:
        for m in db.messages:
            if RIGCTL_NODE not in m.senders:
                frames_per_cycle(m, sim_frame_s)
                start_delay_frames(m, sim_frame_s)
    dbc_valve = valve_range(db)
    if dbc_valve != VALVE:
        raise ConfigError(
            f"can.dbc: its valve range {dbc_valve.min_regulated_bar:g}–{dbc_valve.max_bar:g} bar is not "
            f"the shipped contract's {VALVE.min_regulated_bar:g}–{VALVE.max_bar:g} bar rigctl validates against"
        )
    if plant_valve_bar is not None:
        lo, hi = plant_valve_bar
        if (lo, hi) != (dbc_valve.min_regulated_bar, dbc_valve.max_bar):
            raise ConfigError(
                f"plant.valve: min_regulated_bar/max_regulated_bar {lo:g}/{hi:g} bar disagree with the DBC's "
                f"valve range {dbc_valve.min_regulated_bar:g}–{dbc_valve.max_bar:g} bar (rule: the same valve)"
            )
