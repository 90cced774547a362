"""``adhesion``: an adhesion-seeking regulator that brakes at the creep-force peak it observes.

Why this shape. On this rig the creep force rises steeply with creepage, saturates at ~0.05 % and peaks at
0.1–0.3 % (paper, Tables 4–5); past the peak the force falls with sliding velocity (3–4 % of μ0 per cm/s),
which makes the wheel's slip mode *unstable* with a time constant of a few ms — far faster than the valve
(≈10 ms dead time + 50 ms lag). No pressure loop can hold the wheel on the falling side; it can only stay on
the rising side, close to the top, and get back quickly when it falls over. So the regulator works on the
*force* axis, not the creepage axis:

1. **Observer.** F̂ = (T_brake + J_w·dω/dt)/r from the force beam and the encoder (both wheels), low-passed
   over a few ms. This is the contact force actually transmitted, whatever the friction law.
2. **Peak tracking.** A force target F* (what the contact can carry) is learned. When the wheel falls over
   the peak (slide velocity above the trip threshold: 0.6 % of V, but at most twice the learned peak
   creepage, at least 15 mm/s), the largest F̂ seen since the slide began *is* the peak: F* is set just below
   it, the creepage where the force reached its plateau becomes the learned peak creepage ξ*, and the
   caliper is vented until the wheel re-accelerates. While the wheel rolls, F* moves along the curve:

   * **stiffness test** (needs the contact's creep stiffness f11 from the context): σ = F̂/(f11·ξ), the
     observed force over what a linear contact would carry at the observed creepage, is ~1 on the steep part
     of any curve and 0.1–0.3 at its top, whatever μ0 is. On the steep part F* climbs as fast as the valve
     follows (it may lead F̂ by up to 80 %), up to the known peak. At the known peak, a σ twice the one
     measured at that peak, held 50 ms and ≥ 0.3 s after the last slide (re-application transients read
     stiff), means the curve has changed — a low-adhesion patch has ended — and the peak is forgotten;
   * below the known peak: +60 %/s far below ξ* (under 0.35 ξ*), else +10 %/s;
   * at and above it, a **creepage regulation on the flat top**: F* moves at 0.15/s × (x_ref − ξ/ξ*), where
     the force says little but the creepage tells how near the cliff is; x_ref keeps a fixed 4 mm/s of slide
     velocity below the peak's (0.6–0.75 of ξ*: nearer where ξ*·V stands above the encoders' noise); past the
     knee (0.85 ξ*) −2 %/s. ξ* is carried to the current speed as ξ*·(V_learned/V)^0.3 (the peak moves to
     larger creepage as V falls);
   * **periodic probe** where σ cannot be read (small forces at low speed): at a learned peak, after a quiet
     time (0.3 s, doubling after each "no"), F* ramps above it; a force that follows 6 % past the peak means
     the peak was a patch's (forgotten, F* climbs at a demand-like rate), a slide, σ at the top or the knee
     means it was real (F* goes back);
   * **after an adhesion drop at low speed** (below 8 m/s, where σ cannot read the steep part at the force
     re-applied after a vent), F* climbs at the probe's demand-like rate until a slide or the knee;
   * **falling adhesion**: two over-braking slides in a row whose learned peaks fell (each by > 2 % and faster
     than 0.1/s) arm a trend: F* and the known peak fall at that rate (also while dumped), the re-application
     backs off to 0.9 × the peak, and the flat-top probes do not push F* up, for 3 × the slides' interval.
3. **Torque and pressure.** The brake torque that transmits F* with the wheel decelerating at the roller's
   rate is T* = F*·r − J_w·a/r. It is turned into pressure with a gain learned on line (measured torque over
   measured pressure, which absorbs pad-μ and piston-area uncertainty), trimmed by an integrator on the
   measured torque.
4. **Valve.** Below 1 bar the valve cannot regulate, so the wanted pressure is produced by pulse-density
   modulation between vent and 1 bar (:class:`ValveShaper`); the caliper's lag averages the pulses.

Before the first slide F* is unknown and the demand passes, limited by the knee test. A sudden drop of
adhesion is just a slide that teaches a much lower F*; the end of a low-adhesion patch is found by the
stiffness test. Without f11 in the context (0), the steep part is told by ξ < 0.35 ξ* alone and a known
peak may be exceeded quickly only after ``quiet_s`` without a slide (the earlier, slower behaviour).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from enum import IntEnum

from rigctl.antiskid.base import ControllerContext, ControllerOutput
from rigctl.antiskid.common import (
    LowPass,
    RecentPeak,
    ReferenceSpeed,
    ValveShaper,
    effective_wheel_mass_kg,
)
from rigctl.base.state import RigState


class AdhesionMode(IntEnum):
    FOLLOW = 0
    """Demand passes (limited by the knee test) until the first slide teaches F*."""
    TRACK = 1
    """Braking at F*, probing upward."""
    DUMP = 2
    """Wheel fell over the peak: vented until it re-accelerates."""


# AdhesionMode's members as module constants for the per-cycle tests (as ``control/phases.py`` does for
# Phase): an Enum class's attribute look-up goes through EnumType's ``__getattr__`` hook (CPython 3.11, ~0.2
# µs), a module global's is ~25 ns, and ``update`` made 6-8 of them a braking cycle. The same objects:
# tests/antiskid/test_adhesion_fast.py holds them to the members.
_FOLLOW = AdhesionMode.FOLLOW
_TRACK = AdhesionMode.TRACK
_DUMP = AdhesionMode.DUMP


@dataclass(frozen=True)
class AdhesionParams:
    reference: str = "roller"
    """``roller`` (the rig's roller speed) or ``wheel`` (estimated from the wheel alone)."""
    observer_tau_s: float = 0.004
    slip_tau_s: float = 0.003
    trip_creepage: float = 0.006
    """A slide is declared above max(trip_slide_min_mps, trip_creepage·v_ref) of slide velocity."""
    trip_slide_min_mps: float = 0.015
    trip_peak_multiple: float = 2.0
    """Once a peak creepage ξ* is learned, the trip is also capped at this multiple of ξ*·v_ref (0 = off):
    at low adhesion the peak is at 5–13 mm/s of slide and a trip at 0.6 %·V lets the wheel slide far."""
    recover_fraction: float = 0.4
    """Dump ends when the slide velocity is back under this fraction of the trip threshold."""
    reapply_lead_s: float = 0.03
    """Re-apply when the re-accelerating wheel will have recovered within this time (valve dead time + rise)."""
    onset_fraction: float = 0.5
    """A slide 'began' when the slide velocity last was under this fraction of the trip threshold."""
    onset_lookback_s: float = 0.03
    """The peak is searched from this long before the onset (the force peaks just before the slip grows)."""
    peak_plateau: float = 0.99
    """The learned peak creepage is where the force first came within this fraction of the observed peak."""
    peak_creepage_bounds: tuple[float, float] = (0.0003, 0.006)
    backoff: float = 0.95
    """F* after a slide, as a fraction of the peak force just observed."""
    refall_accel_mps2: float = 5.0
    """While recovering, a wheel decelerating this much faster than the roller is sliding again."""
    probe_reached: float = 0.97
    """F* rises only once the observed force has reached this fraction of it (not during the valve's lag)."""
    probe_fast_per_s: float = 0.6
    """F* rate while the creepage is under ``linear_fraction`` of the peak creepage (far below the peak)."""
    linear_fraction: float = 0.35
    probe_medium_per_s: float = 0.1
    """F* rate up to ``backoff`` × the last observed peak force."""
    probe_slow_per_s: float = 0.01
    """F* rate above the known peak when the creepage is not measured (wheel reference): creep up on it."""
    knee_backoff_per_s: float = 0.02
    trend_window_s: float = 1.0
    """Falling adhesion (slowly varying rail): two over-braking slides in a row, each less than this after the
    one before and each with a learned peak lower by more than ``trend_min_fall``, show the rail losing
    adhesion under the wheel. F* and the known peak then fall at the mean rate those peaks showed — in TRACK and
    during a dump, so the re-application target has fallen too — instead of waiting for the next slide to find
    the curve lower again (learn-then-hold on 0.4 → 0.07 over 40 m slid every 0.25 s, each a full vent).
    Two falls, not one: one low patch among higher rail is a drop or a single over-braking, not a trend.
    0 = off."""
    trend_min_fall: float = 0.02
    trend_min_rate_per_s: float = 0.1
    """…and falling faster than this: learned peaks scatter by a few % (the observer's transients), and on a
    patch two slides 0.4 s apart 3 % apart armed a trend that held the brake down after the patch's end."""
    trend_backoff: float = 0.9
    """F* after an over-braking slide while a trend holds (the peak goes on falling during the refill)."""
    trend_no_probe: bool = True
    """While a trend holds, the flat-top probes may not raise F* (they would undo the fall it follows); the
    steep-part climb still may (σ says there is force to be had)."""
    trend_rate_max_per_s: float = 1.0
    trend_hold: float = 3.0
    """A trend holds for this many times the interval between its last two slides (a next slide renews it,
    a drop, σ reading steep at the known peak, or its expiry ends it)."""
    quiet_s: float = 1.0
    """Without a creep stiffness in the context only: above the last observed peak force, fast probing needs
    this long without a slide (it keeps a noisy creepage from pushing F* over the top)."""
    stiffness_linear: float = 0.7
    """Stiffness test: while σ = F̂/(f11·ξ) (observed force per wheel over what the linear contact would give at
    the observed creepage) is above this, the contact is on the steep part of its curve whatever μ0 is. True σ
    is 0.1–0.3 at the peak of every curve of the model and 0.4–0.6 at ~95 % of it; the encoders read a
    decelerating wheelset's creepage high (the roller's speed is ~1.5 ms older than the wheel's), so on the
    full stack the steep part reads σ ≈ 0.45–0.6 and the top of a low-adhesion curve 0.15–0.35."""
    stiffness_lead_exit: float = 0.6
    """Leaving the steep part (σ under ``stiffness_linear``) takes the climb's lead back only once σ is under this
    too, or unknown, or a slide — where the rail has been seen changing and F* is still under what it carried (the
    ``lead_keep_*`` gates below); ``stiffness_linear`` (0.7) = at once, as before issue 12's fifteenth round. On the
    stack a dry rail braked at a third of its peak at 10–12 m/s reads σ 0.62–0.74 (the creepage offset of round 6),
    around the threshold: each dip under 0.7 for a few ms took the lead back and F* crept up at ~1 /s behind the
    force over rail carrying three times as much (random μ0 0.04–0.4 at 200 km/h: 0.6 s at 25–35 % of a μ0 0.3
    segment; round 13). Kept everywhere (round 13's build) it also perturbed single drops and patches (the matrix's
    ``drop 100km/h 16t`` over its 1.10) and the recovered rail of the partial-recovery cells."""
    stiffness_lead_exit_min_speed_mps: float = 8.0
    """…only at or above this reference speed: ``probe_max_speed_mps``, above which the steep part's slide at the
    forces after a low segment stands above the encoders' noise."""
    lead_keep_after_drops: int = 1
    """…only once this many adhesion drops have been seen in the stop: the rail has been seen changing (on rail that
    has not, the lead goes at once as before: uniform rail, the first application's climb)."""
    lead_keep_carried: float = 1.0
    """…only while F* is under this multiple of the force the rail was last seen to carry, the largest observed force
    of the last ``lead_carried_window_s`` (0 = no such bound): the lead is kept on the way back to a force the rail
    has just shown it carries, not over it onto an unknown top."""
    lead_carried_window_s: float = 2.0
    """The window of ``lead_keep_carried`` (kept in ten buckets): a few of random rail's 1–10 m segments at 8–25 m/s."""
    lead_keep_below_peak: float = 0.9
    """…and only while F* is under this fraction of the known peak's cap (``backoff`` × the learned peak; no known
    peak: kept; 0 = no such bound): at the top of a curve already learned the lead goes as before."""
    probe_linear_per_s: float = 15.0
    """F* rate on the steep part (σ above ``stiffness_linear``): the valve, not the probe, limits the climb."""
    linear_lead_max: float = 0.8
    """On the steep part F* may lead the observed force by up to this fraction (from σ = ``stiffness_full_lead``
    on, none at ``stiffness_linear``): the valve's lag needs a lead to climb at more than ~0.6 /s."""
    drop_stiffness: float = 0.7
    """A slide that begins with σ above this (the steep part) is an adhesion drop, not over-braking."""
    drop_lookback_s: float = 0.03
    """σ is taken this long before the slide's onset (the 20 ms creepage filter already feels the slide)."""
    drop_torque_rise: float = 0.03
    drop_torque_rise_min_nm: float = 0.3
    """…and the brake torque rose by less than this fraction (plus this many N·m) over that time."""
    roller_age_s: float = 0.0007
    """How much older the roller's speed estimate is than the wheel's (the encoders' frame periods and phases):
    the apparent slide of a rolling, decelerating wheelset is this × |a| (0.6–0.8 ms measured against the
    truth on the full stack and on the harness). The stiffness test takes it out."""
    stiffness_creepage_floor: float = 2e-5
    """The corrected creepage is floored here (noise can take it to zero): σ then reads at most ~F/(f11·floor)."""
    creep_offset_force_n: float = 10.0
    """The stack's creepage carries an offset over what the force implies (~6.5e-5 at zero force: 0.8 mm/s of slide
    at 12 m/s, 0.2 mm/s at 3 m/s, where it is 3–4 × the steep part's true slide at 60–70 N and σ read 0.3–0.46 on
    rail whose σ is ~1). It is estimated online, before the first slide, as the creepage (less the roller's age
    bias) seen while the observed force is under this (0 = off), and taken out of the creepage that σ and the
    low-speed creepage test read (issue 12, tenth round, addendum)."""
    creep_offset_tau_s: float = 0.2
    creep_offset_max: float = 3e-4
    """The estimate is held within [0, this]."""
    creep_offset_max_speed_mps: float = 4.0
    """…and taken out only below this reference speed (the low-speed end of the stop, where a low segment's learned
    peak was held over better rail); above it σ's thresholds were set on the creepage as read."""
    creep_offset_after_drop: bool = True
    """…and only once an adhesion drop has been seen in this stop (the rail changes): at the top of uniform μ0 0.05–0.07
    rail at 50 km/h the corrected σ reads 0.45–1.3 and the probes slid the wheel (+0.015–0.032 × ideal)."""
    stiffness_tau_s: float = 0.02
    """Filter of the creepage used by the stiffness test."""
    stiffer_after_slide_s: float = 0.05
    """The 'curve has changed' test waits this long after a slide (re-application transients read stiff)."""
    stiffer: float = 2.0
    """At the known peak force, a stiffness this many times the one measured at that peak means the curve has
    changed (σ at the top of a low-adhesion curve reads ~0.17, the steep part of a dry one ~0.5)."""
    stiffer_hold_s: float = 0.02
    """… held this long at that force: while the force is still rising the filtered creepage lags and σ reads
    high for a few tens of ms."""
    stiffer_reached: float = 0.85
    """…once the observed force has reached this fraction of F*: the valve's lag makes the last few % of a
    small step take 100 ms or more, and on rail that changes every few metres that wait was the whole dry
    stretch between two patches. σ is read at the force reached."""
    stiffer_after_overbraking_s: float = 0.3
    """…and, after a slide that was over-braking (its peak is real, the curve has not changed), this long: the
    caliper refilling through the steep part reads σ steep at 85 % of F*, and forgetting the true peak there
    made the dry rail slide every 0.5 s (200 km/h, 12 t). (Asking σ > 0.9 instead of waiting: stack 1.068 on
    dry 150 km/h 12 t but 1.090 on the matrix patch, whose end the stack's σ reads at only 0.6–0.9; 0.7–0.8
    slid the dry 12 t rail 20 times: 1.27.)"""
    stiffer_settled_band: float = 0.03
    """…or, sooner than that, once the observed force has stayed within this fraction of F* for
    ``stiffer_settled_s`` (0 = off): the refill transient that reads stiff is over when the force stands at
    F*, and a contact that still reads steep there is not at the top of the curve it slid on (on the stack, a
    2 m dry stretch between two μ0 0.07 patches at 100 km/h lasts 0.25 s: the 0.3 s wait held the patch's
    peak over all of it)."""
    stiffer_settled_s: float = 0.04
    stiffer_after_refill: bool = True
    """The wait after an over-braking slide (``stiffer_after_overbraking_s``) counts only once the refill is over: the
    observed force has reached ``stiffer_refilled`` of F* since the slide (False: a timer alone, as before issue 12's
    thirteenth round). With the ×2 slow valve the refill after an over-braking slide on uniform μ0 0.07 rail at
    5–10 m/s was still at 85–90 % of F* 0.3 s after the slide, where the refill reads σ 0.8–2 (the stack's σ
    over-reads a low rail's contact at low speed); the test forgot the true peak there, the climb slid the wheel
    again, and so every 0.45 s for the stop's last 10 s (``valve-slow drop 0.4-0.07 200km/h 16t``: 28 dumps). The
    settled-force path already waits for the force; the timer now does too."""
    stiffer_refilled: float = 0.95
    """The refill is over once the observed force has reached this fraction of F* (not ``probe_reached``: the force
    often stands 3–4 % under F* after a refill, and on the harness's 2 m patches every 5 m the test then never ran)."""
    stiffness_min_speed_mps: float = 3.0
    """Below this roller speed the stiffness test is not used: the steep part's slide at any force the rig
    carries (F/(2·f11)·V < 1 mm/s) is below the encoders' noise and bias, and σ read 'steep' on the flat top
    (on the full stack, 50 km/h cells: repeated slides in the last third of the stop)."""
    stiffness_reset_slide_mps: float = 0.005
    """After a slide, the stiffness test's creepage filter restarts once the slide is back under this (0 = off)."""
    stiffness_max_valid: float = 2.5
    """A σ above this is not physical (σ ≤ 1 on any curve): the creepage is lost in the noise, σ is unknown."""
    stiffness_over_valid_linear: bool = True
    """…but it cannot be the top of a curve either (there the creepage is large, far above the noise): above
    ``stiffness_min_speed_mps`` a σ too high to read counts as the steep part for the climb and for the "curve has
    changed" test. On the stack a dry rail braked at a third of its peak after a low segment reads σ flickering
    between 1.5 and 'too stiff' at 8 m/s; taken for 'not steep', each flicker took the climb's lead back and F*
    stood at the low segment's force over the better rail (issue 12, eleventh round). False = the old reading."""
    stiffness_over_valid_min_slide_mps: float = 0.008
    """…only where the learned peak's slide velocity ξ*·V is at least this (4 × the encoders' ~2 mm/s of noise): at
    3.3 m/s (ξ*·V ~6 mm/s) the stack read σ 1.5–2 and 'too stiff' at 94 % of a dry rail's peak, the peak was
    forgotten and the climb locked the wheel 0.28 s (random μ0 0.06–0.4, 80 km/h, 20 t, seed 11)."""
    follow_sigma_knee: float = 0.3
    """Before the first slide, σ under this (near the top of the curve, true σ 0.1–0.3 at the peak) stops the
    demand from being followed further, at the force reached: the prior peak creepage's knee test comes too
    late on dry rail at low speed (the peak is at 0.23 % there) and with a slow valve. 0 = off."""
    follow_min_bar: float = 1.5
    """…while the caliper pressure is above this (σ at the first few N is noise)."""
    follow_knee_min_slide_mps: float = 0.005
    """The first application's knee test (creepage past ``knee`` × ξ*) counts only where that creepage is this
    much slide velocity or more: at 5 km/h (0.62 m/s) the knee is 1.6 mm/s, inside the encoders' noise, and the
    noise alone ended the follow at the brake's first cycle with F* at the observed force then, −0.008 N,
    which F*'s multiplicative climb could never leave: no brake for 120 s (16 t, dry rail). Below it the demand
    is followed until the first slide (detected at ``trip_slide_min_mps``) or the σ knee."""
    stiffness_full_lead: float = 1.0
    """σ from which the full lead is allowed (the lead grows linearly from ``stiffness_linear``): with the
    encoders' lag a truly linear contact reads σ ≈ 0.5–0.9, not 1."""
    knee: float = 0.85
    """Probing stops when creepage reaches this fraction of the learned peak creepage."""
    peak_creepage_prior: float = 0.003
    """Peak creepage assumed before the first slide: the dry-rail end (paper, Table 4: 0.17–0.26 %; the
    model's heavier axles a little more). Lower real peaks are found by the first slide."""
    peak_creepage_memory_s: float = 60.0
    """Time constant with which a learned peak creepage relaxes back to the prior (a peak creepage learned
    too small would otherwise keep the regulator below the top for the rest of the stop)."""
    peak_creepage_speed_exponent: float = 0.3
    """The peak creepage grows as the speed falls (the friction falls with sliding velocity ξ·V): the learned
    value is carried to the current speed as ξ*·(V_learned/V)^this (the model's curves: 0.25–0.35)."""
    creep_regulation_per_s: float = 0.15
    """Above the last observed peak force, F* moves at this rate times (``creep_ref`` − ξ/ξ*): a creepage
    regulation on the flat top, where the force says little and the creepage tells how near the cliff is."""
    creep_dry_min_mu: float = 0.3
    """Where the peak learned from a slide is at least this adhesion coefficient (F_peak over both wheels' normal
    load: dry rail) and its slide velocity ξ*·V is ``creep_dry_slide_mps`` or more, the flat-top regulation aims up to
    ``creep_ref_max_dry`` of ξ* (still ``creep_ref_margin_mps`` under the peak) at ``creep_regulation_dry_per_s``
    (0 = off; issue 12, tenth round). There the creepage stands far above the encoders' noise, and at 0.15 /s up to
    0.75 ξ* the dry phase of a 200 km/h stop was braked at 0.95–0.96 of its peak, every m/s not shed there costing
    ~5× on the low rail after a late drop (stack ``drop-late 0.4-0.07 200km/h 12t`` 1.275). Not by ξ*·V alone: on
    the μ0 0.2 rail of a partial recovery at 13 m/s ξ*·V is ~25 mm/s too, and aiming at 0.85 ξ* there slid it four
    times instead of two (stack, probe ``partial 0.35-0.06-0.2 120km/h 16t`` 1.090 → 1.102)."""
    creep_dry_slide_mps: float = 0.02
    creep_ref_max_dry: float = 0.85
    creep_regulation_dry_per_s: float = 0.3
    creep_ref: float = 0.6
    """Creepage aimed at on the flat top, as a fraction of the peak creepage (≥ 99 % of the peak force), where
    the peak's slide velocity is small against the encoders' noise (low adhesion, low speed)."""
    creep_ref_max: float = 0.75
    creep_ref_margin_mps: float = 0.004
    """The creepage aimed at is 1 − margin/(ξ*·V) of ξ*, within [``creep_ref``, ``creep_ref_max``]: a fixed
    margin of slide velocity below the peak's. Where ξ*·V is 20–40 mm/s (dry rail, high speed) 0.6·ξ* left
    5–7 % of the force unused (harness: dry 12 t cells 1.06–1.075 against the reference's 1.02); where it is
    6–10 mm/s (μ0 0.07) 0.6 is all the noise allows (0.7–0.8 there: more slides, +0.01–0.03)."""
    knee_tau_s: float = 0.02
    """Filter of the creepage used by the knee test and the probing rate."""
    torque_trim_tau_s: float = 0.15
    trim_settled_bar: float = 0.15
    """The trim integrates only while the caliper pressure has reached the command (not during the valve's lag)."""
    shaper_integral_band_bar: float = 0.1
    """``ValveShaper.integral_band_bar``: the 1-bar pulses' sigma-delta integral runs only near the wanted
    pressure, so a refill from vent does not wind it up and overshoot (0 = as before; issue 12, seventh round)."""
    trim_pulsed_mean: bool = True
    """While the wanted pressure is below the valve's minimum (made by 1-bar pulses), "reached" is judged against
    that wanted pressure — the mean the pulses make — not the pulse's 0 or 1 bar, which the measured pressure
    never settles at. Off, the trim froze for as long as the pulses ran: a trim left at −0.06 bar held the force
    at 93 % of F* for seconds, under the 97 % at which F* may rise (issue 12, seventh round)."""
    gain_tau_s: float = 0.05
    gain_min_bar: float = 0.5
    """Torque per bar is learned from measured torque / measured pressure above this pressure."""
    torque_per_bar_prior_nm: float = 4.7
    """Brake torque per bar before the on-line estimate has data (2 calipers × μ_pad 0.4 × r_b 0.0725 m × one 32 mm piston: 4.66 Nm/bar)."""
    min_speed_mps: float = 0.3
    """Below this reference speed creepage means nothing: no regulation (see ``low_speed_floor_bar``)."""
    low_speed_floor_bar: float = 0.3
    """Below ``min_speed_mps`` after a slide the brake holds F*'s torque, at least this (mean) pressure."""
    low_speed_release_ratio: float = 0.5
    """Below ``min_speed_mps`` the brake is let go while the wheel turns slower than this fraction of the
    reference speed (a lock beginning), until it is back above ``low_speed_reapply_ratio`` of it; each such
    lock takes F* down to ``low_speed_backoff`` of itself (or of the largest force of the last 0.5 s where
    nothing was learned). 0 = off: the held torque stood, and at μ0 0.02 (50 km/h, 12 t) it locked the wheel
    from 0.28 m/s to the stop (0.65 s above 0.2 m/s, a flat on the test wheel)."""
    low_speed_reapply_ratio: float = 0.9
    low_speed_release_min_mps: float = 0.05
    """No release below this reference speed (the stop speed): there the rig is at rest."""
    low_speed_backoff: float = 0.8
    low_speed_hold_after_knee: bool = True
    """…and also where no slide happened but the first application stopped following the demand (the knee
    test): with the 1-bar pulses no longer overshooting (``shaper_integral_band_bar``) a μ0 0.03 stop may
    never slide, and the full demand below ``min_speed_mps`` then locked the wheel for the stop's last 1.1 s
    (issue 12, seventh round; ``test_the_last_centimetres_of_a_low_adhesion_stop_do_not_lock_the_wheel``)."""
    low_speed_hold_trim: bool = True
    """That hold keeps the torque trim learned above ``min_speed_mps`` (it was reset to 0: since the trim also runs
    under the 1-bar pulses, ``trim_pulsed_mean``, a trim of −0.05 bar dropped at 0.3 m/s put the force ~9 % over
    F* and slid the wheel), and the torque per bar is not learned below ``min_speed_mps`` (a locked wheel's
    static pad torque reads a low gain, the hold's pressure rose with it to 5 bar: a runaway that kept the
    wheel locked; issue 12, seventh round)."""
    low_speed_hold_latch: bool = True
    """Once that hold has begun it lasts to the end of the brake: the reference speed dithers around
    ``min_speed_mps`` at the end of a stop, and a cycle back above it re-entered the first application's
    FOLLOW mode, which passed the full demand — 8 bar for a few ms at 0.3 m/s, enough to lock the wheel for
    the stop's last 1.1 s on μ0 0.03 (issue 12, seventh round)."""
    max_dump_s: float = 1.8
    """Safety timer: a dump never lasts longer than this (then F* restarts from the observed force): under
    EN 15595's 2.0 s (rig scale) limit on continuous release. A deep slide at high speed on very low adhesion
    needs more than a second to spin the wheel back up (the sliding force is small)."""
    drop_return: float = 0.95
    """After an adhesion drop, once the contact reads steep again, F* returns at once to this fraction of the
    force carried before the drop (0 = climb from the force seen)."""
    drop_return_seen: float = 0.6
    """…and at once, at the re-application, where the force pushing the recovering wheel is already this
    fraction of the force carried before the drop (0 = off; issue 12, eighth round): a sliding wheel is pushed
    by less than its rail's peak, so the rail under it carries at least that again — the patch has passed.
    On a patch the sliding force is a small part of the pre-drop force (μ0 0.07 after dry rail: 27–50 N of
    360 N; 0.2 after 0.4: ~0.3). Without it the refill aimed at 0.95 × the force seen (~4.5 bar) and went on
    to the pre-drop force only once σ read steep, 30–50 ms into the refill: on 2 m patches every 5 m (100 km/h)
    the force then reached 250 N ~30 ms later than the causal reference's, each patch."""
    sigma_top: float = 0.0
    """σ (filtered over ``sigma_top_tau_s``) under this means the contact is near the top of its curve: F*
    backs off at up to ``sigma_top_rate_per_s`` (0 = off)."""
    sigma_top_tau_s: float = 0.05
    sigma_top_rate_per_s: float = 1.0
    sigma_top_after_s: float = 0.15
    slide_force_drop: float = 0.3
    """A slide taken for over-braking whose mean observed force while dumped (from ``slide_force_after_s`` on)
    stays under this fraction of the peak just learned was an adhesion drop after all (0 = off)."""
    slide_force_after_s: float = 0.03
    partial_dump: float = 0.6
    """After over-braking (not after an adhesion drop) the caliper is taken to this fraction of F*'s torque
    instead of vented, while the slide stays under ``deep_slide_multiple`` × the trip (0 = always vent)."""
    deep_slide_multiple: float = 3.0
    partial_dump_max_s: float = 0.15
    """…and for at most this long: a wheel that has not come back by then is vented."""
    probe_interval_s: float = 0.3
    """Periodic probe (0 = off). At a learned peak, after this long without a slide and without a probe, F* is
    ramped above it to ask whether the rail carries more. Where σ cannot tell a linear contact from the top
    (small forces at low speed: the full stack reads σ 0.4–0.6 on a dry rail braked at 20 % of its peak, the
    0.15–0.35 of a top, and the 0.7 of the steep-part test never comes) a peak learned on a patch was held on
    the dry rail after it for the rest of the stop (0.5 m patches at 50 km/h: 2.57 × ideal). Each probe the
    rail answers "no" (a slide, σ at the top, the knee, or a force that does not follow) multiplies the
    interval by ``probe_interval_growth`` (up to ``probe_interval_max_s``), so a uniform rail pays a few probes
    per stop; one the force follows resets it."""
    probe_interval_max_s: float = 30.0
    probe_interval_growth: float = 2.0
    probe_ramp_per_s: float = 0.3
    """A probe ramps F* up at this rate (a ramp, not a step: a +15 % step slid the wheel deep, 300–400 mm/s,
    wherever the learned peak was real; and slowly: the valve's ~65 ms of dead time and lag carry the ramp's
    last few % past the moment the top is read, and at 1 /s that was enough to slide the wheel after every
    probe the rail answered "no" — harness, dry 50 km/h: +0.03 each cell) …"""
    probe_margin: float = 0.06
    """… until the force is this fraction above the learned peak (the rail carries more: the peak is forgotten
    and F* climbs at ``probe_climb_per_s``) …"""
    probe_timeout_s: float = 0.6
    """… or this long has passed, the creepage reached the knee, or σ fell under ``follow_sigma_knee`` (the top,
    read as the first application reads it): F* goes back to where it was, before the wheel falls over."""
    probe_creep_readable_mps: float = 0.01
    """Probes only where the peak's slide velocity ξ*·V is under this: above it the flat-top creepage regulation
    reads how near the top is (dry rail at speed), and a probe would only cost a slide."""
    probe_max_speed_mps: float = 8.0
    """…and only below this speed: above it the steep part's slide at the forces after a patch stands above the
    encoders' noise, σ reads a patch's end (0.85–1.3 at 100–200 km/h) and the "curve has changed" test answers
    it; a probe there, on a low rail whose top σ reads 0.45–0.7, only cost a slide (and its 0.3 s wait: matrix
    patch 200 km/h 1.032 → 1.045, drop 100 km/h 1.099 → 1.116)."""
    probe_creep_far: float = 0.2
    """…or where the creepage is under this fraction of the learned peak's: far below any top, whatever that
    learned peak says (a peak learned from a deep slide puts ξ*·V above the margin on any rail)."""
    probe_sigma_top: float = 0.42
    """…and only while σ (over 50 ms, readable now: above ``stiffness_min_speed_mps``) is between this and
    ``stiffness_linear``: under it σ already reads the top (the stack's uniform μ0 0.07 rail reads 0.35–0.42
    at its learned peak; the dry rail after a patch 0.45–0.55). Below 3 m/s σ is unknown and what is left of
    the stop is too short for a probe the rail answers with a slide to pay (uniform 50 km/h cells +0.01)."""
    probe_low_speed_creep: float = 0.2
    """Below ``stiffness_min_speed_mps`` (σ unknown) the probe also runs where the creepage, filtered over
    ``probe_low_speed_creep_tau_s``, stays under this fraction of the learned peak's (0 = off): at a learned
    peak the flat-top regulation holds the creepage near ``creep_ref`` (0.6) of it, so a contact that carries
    that force at a small part of the peak creepage is not at its top — the peak was learned on a lower rail
    (random rail at 50 km/h on the stack: a μ0 0.08 segment's 74 N held from 2.6 m/s to the stop over rail
    carrying 180–250 N, 2.5 s at a third of the peak). On uniform rail the creepage stands near the aim — but
    the stack reads it lower as the speed estimate's window grows below ~2.5 m/s (0.25–0.3 of ξ* at the top of
    uniform μ0 0.14 rail, 50 km/h): at 0.3 a probe there slid the wheel (+0.008), at 0.2 the probe stays off
    uniform rail. A "no" is answered by the knee or a slide, σ being unknown. Not where the learned peak's
    torque is under what 1 bar gives: there the force is made by pulses whose ripple the creepage reads (μ0 0.03
    at 50 km/h: the probes slid the wheel 29 times more and locked it for 1.1 s at the end of the stop)."""
    probe_low_speed_creep_tau_s: float = 0.1
    probe_climb_per_s: float = 6.0
    """After a probe the force followed, F* climbs at this rate (a demand-like ramp: ~8 bar/s from 1.5 bar)
    while the force keeps up, until a slide or the creepage knee; 0.6 /s (the old climb after forgetting a
    peak) took 2.8 s from a patch's force back to the dry rail's at 50 km/h."""
    probe_climb_lag: float = 0.4
    """…F* leads the force by at most this fraction during that climb (the valve's lag at that rate)."""
    drop_climb: bool = True
    """After an adhesion drop below ``probe_max_speed_mps`` (where σ cannot read the steep part at the small
    forces after a vent), F* climbs at ``probe_climb_per_s`` from the force seen at recovery until a slide or
    the creepage knee, instead of at ``probe_fast_per_s``."""
    recover_timeout_s: float = 0.1
    """A wheel still sliding beyond the trip this long after re-application, and not re-accelerating, has not
    recovered: it is dumped again (a locked wheel would otherwise stay locked under the re-applied brake)."""
    creep_fall: float = 0.65
    """"The rail carries more", read from the creepage (issue 12, eighth round; 0 = off). At the learned peak
    (the observed force within ``creep_fall_band`` of F*, F* at the known peak, ≥ ``creep_fall_after_slide_s``
    after a slide, no probe or climb running), a creepage (filtered over ``creep_fall_fast_tau_s``) that falls
    under this fraction of what it was at the same force (filtered over ``creep_fall_slow_tau_s`` since the
    force came there, the 40 ms force not below the slow one by more than ``creep_fall_force_tol``) says the
    curve under the wheel got stiffer: the rail improved. The learned peak is then forgotten and F* climbs as
    after a probe the force followed (``probe_climb_per_s``, until a slide or the knee). Unlike a test against
    the stiffness or the creepage learned at that peak, it compares the contact with itself moments before,
    so a mislearned ξ* or the stack's σ bias at small forces does not fool it; it needs no timer and no valve
    model, and it works where σ is unknown (below 3 m/s). On ``recovery 0.1-0.4 50km/h 22.5t ramp0.3`` the
    creepage fell 0.50 → 0.23 of ξ* at the same 170 N when the rail recovered; the flat-top regulation alone
    raised F* at ~5 %/s from there, the probe after its 0.3 s quiet time at 0.3 /s."""
    creep_fall_min_speed_mps: float = 3.0
    """…and only above this roller speed: below ~2.5 m/s the encoders' speed windows grow (``min_counts``), the
    roller's and the wheel's at different speeds, and the creepage read at a steady force steps down by half
    where a window lengthens (stack, uniform μ0 0.14 at 50 km/h: 0.36 → 0.20 of ξ* at 2.4 m/s; μ0 0.2: 1.0 →
    0.23 at 0.8 m/s). Read as a better rail, each step climbed the wheel into a slide (+0.008; a 0.05 s lock)."""
    creep_fall_pulsed: float = 0.0
    """Where F*'s torque is under what 1 bar gives (the force made by pulses between vent and 1 bar, at the peak
    of a very low rail or of a patch) the fall must reach this fraction instead (0 = never there): the creepage
    at the top of the curve swings with the pulses' ripple (harness, μ0 0.05 50 km/h 12 t: 0.97 → 0.5 of ξ* at
    a steady 46 N, read as a better rail: 1.045 → 1.066)."""
    creep_fall_band: float = 0.03
    creep_fall_after_slide_s: float = 0.1
    creep_fall_fast_tau_s: float = 0.04
    creep_fall_slow_tau_s: float = 0.5
    creep_fall_force_tol: float = 0.01
    exit_push: float = 1.5
    """The rail after a patch pushes the sliding wheel back up (issue 12, ninth round; 0 = off). While the wheel is
    dumped (from ``slide_force_after_s`` on) and until it has recovered, the observed force F̂ = T/r + m_w·a is the
    force the rail under it gives a sliding wheel — less than that rail's peak (stack, uniform rail: ≤ 0.84 of
    the learned peak). Where it exceeds this multiple of the largest force seen before the slide (the peak just
    learned, or a drop's pre-drop force), the wheel has left the rail it slid on for one that carries more: that
    peak was a patch's. It is forgotten, F* goes to ``backoff`` × the push (at least) and climbs as after a probe
    the force followed (``probe_climb_per_s``) until a slide or the knee teaches the new rail's peak. Not after a
    re-trip of a wheel that never rolled again (``recover_timeout_s``): its "peak" is no observation of the rail.
    On the stack the first slides of 1 m patches every 4 m at 80 km/h taught the patch's 57 N, and on the dry
    stretches the brake held 55 N over rail carrying 350 N (2.25 × ideal): a wheel that comes off a patch still
    sliding is pushed by 100–160 N."""
    exit_push_climb: bool = True
    """…and F* then climbs as after a probe the force followed; False: the push becomes the known peak instead
    (stack, 0.5 m patches at 50 km/h: 1.533 instead of 1.291)."""
    exit_push_min_n: float = 5.0
    """…and by at least this many newtons more than that peak (the observer's noise at a few N of force)."""
    drop_climb_to_peak: bool = True
    """The climb after an adhesion drop below ``probe_max_speed_mps`` (``drop_climb``) also runs where a peak is
    still known — a slide taken for over-braking that ``slide_force_drop`` then found to be a drop gets back the
    peak learned before it — from the force seen at recovery up to ``backoff`` × that peak, where it ends (the
    regulation at the known peak, its probe and ``creep_fall`` go on from there; a slide on the way teaches the
    new rail's peak). Off, that re-application climbed by ``probe_fast_per_s`` gated by ``probe_reached``, which
    the valve's lag and the 1-bar pulses held to ~25 %/s (issue 12, tenth round; harness ``random 0.05-0.3
    100km/h 16t seed1``: the wheel came off a μ0 0.058 segment at 3 m/s onto μ0 0.23 rail with F* at 43 N and a
    known 257 N peak, and took 2.2 s to climb to 140 N — 40 % of the stop's lost force in 1.7 s)."""
    probe_min_speed_mps: float = 2.0
    """No periodic probe starts below this reference speed (0 = off; issue 12, twelfth round): below ~2 m/s a slide
    at a dry rail's force stops the wheel within the valve's dead time and first vent (at 0.9 m/s in ~20 ms), and
    the wheel stays locked until the caliper is under ~0.5 bar (~0.12 s from 4 bar); what is left of the stop is
    too short for what a probe finds to pay (stack, ``random 0.05-0.4 50km/h 12t seed3 ramp0.3``: a probe begun at
    1.57 m/s followed, its climb slid the wheel at 0.89 m/s and locked it 0.114 s)."""
    patch_cap_after_drops: int = 3
    """Where this many adhesion drops have been seen in the stop (the rail changes again and again: repeated patches)
    F* is held under ``f_low + m_w·V/patch_cap_time_s`` (0 = off; issue 12, twelfth round): f_low the least force
    the lowest rail seen pushed a dumped wheel with, m_w the wheel's effective mass. A brake meeting the next patch
    at more than that stops the wheel before the vent has taken the torque under the patch's force, and at low speed
    the wheel then stays locked (stack, ``repeated 0.05x3m/10m 150km/h 22.5t ramp0.3``: patches met at 8 bar at 5.3
    and 0.9 m/s locked the wheel 0.20 and 0.15 s; the causal reference locks there too). Above ~7 m/s the cap is
    over what 8 bar gives and does nothing."""
    patch_cap_time_s: float = 0.07
    """The time over which the brake's excess over the patch's force stops the wheel before the vent removes it:
    the valve's dead time, its first lag and the trip's detection (0.02 + 0.05 s nominal)."""


@dataclass
class AdhesionSeeker:
    params: AdhesionParams = field(default_factory=AdhesionParams)
    name: str = "adhesion"

    def reset(self, ctx: ControllerContext) -> None:
        p = self.params
        self.ctx = ctx
        self.m_w_kg = effective_wheel_mass_kg(ctx)
        self.mode = _FOLLOW
        self.t_mode_s = 0.0
        self.f_target_n = math.inf
        self.f_peak_n = math.inf
        self.peak_creepage = p.peak_creepage_prior
        self.xi_learned = p.peak_creepage_prior
        self.v_learned = math.nan
        self.force = LowPass(p.observer_tau_s)
        self.slide = LowPass(p.slip_tau_s)
        self.creep_slow = LowPass(p.knee_tau_s)
        self.creep_stiff = LowPass(p.stiffness_tau_s)
        self.x_slow = LowPass(p.probe_low_speed_creep_tau_s, 1.0)
        self.creep_offset_filter = LowPass(p.creep_offset_tau_s)
        self.creep_offset = 0.0
        self.accel = LowPass(p.stiffness_tau_s)
        self.sigma_filter = LowPass(p.sigma_top_tau_s)
        self.sigma_slow = math.inf
        self.trim_bar = 0.0
        self.window = RecentPeak(0.5)
        self.t_onset_s = 0.0
        self.ref = ReferenceSpeed(source=p.reference, mass_kg=ctx.mass_kg)
        self.valve = ValveShaper(
            min_bar=ctx.valve_min_bar,
            max_bar=ctx.valve_max_bar,
            tau_s=ctx.valve_time_constant_s,
            integral_band_bar=p.shaper_integral_band_bar,
        )
        self.last_cmd_bar = 0.0
        self.last_wanted_bar = 0.0
        self.slides = 0
        self.limited = False
        self.low_latched = False
        self.recovering = False
        self.stiff_reset_pending = False
        self.f_linear_from_n = 0.0
        self.dump_force_sum = 0.0
        self.dump_force_n = 0
        self.dump_force_max = -math.inf
        self.exit_pushed = False
        self.push_ref_n = math.inf
        self.exit_pushes = 0
        self.learned_before: tuple[float, float, float, float] = (
            math.inf,
            p.peak_creepage_prior,
            math.nan,
            math.inf,
        )
        self.vented = False
        self.low_lock = False
        self.t_since_slide_s = 0.0
        self.refilled = False
        self.stiffness = math.nan
        self.sigma_over = False
        self.stiffness_at_peak = math.inf
        self.sigma_before: deque[float] = deque(maxlen=max(1, round(p.drop_lookback_s * ctx.rate_hz)))
        self.torque_before: deque[float] = deque(maxlen=max(1, round(p.drop_lookback_s * ctx.rate_hz)))
        self.slide_was_drop = False
        self.f_before_drop_n = math.nan
        self.drops = 0
        self.f_low_rail_n = math.inf
        self.t_stiffer_s = 0.0
        self.t_settled_s = 0.0
        self.linear = False
        self.lead_pending = False
        self.f_carried_n = 0.0
        self.carried_buckets: deque[tuple[float, float]] = deque()
        self.x_knee = 0.0
        self.v_ref_mps = 0.0
        self.trend_rate_per_s = 0.0
        self.trend_until_s = 0.0
        self.trend_last_fall_per_s = 0.0
        self.trend_peak: tuple[float, float] = (math.nan, 0.0)
        self.probe_interval_s = p.probe_interval_s
        self.t_since_probe_s = 0.0
        self.probing = False
        self.t_probe_s = 0.0
        self.probe_from: tuple[float, float] = (math.nan, math.nan)
        self.climbing = False
        self.climb_pending = False
        self.probes = 0
        self.sigma_at_slide = math.nan
        self.creep_fast = LowPass(p.creep_fall_fast_tau_s)
        self.force_fast = LowPass(p.creep_fall_fast_tau_s)
        self.creep_at_peak = LowPass(p.creep_fall_slow_tau_s)
        self.force_at_peak = LowPass(p.creep_fall_slow_tau_s)
        self.creep_falls = 0
        # The stiffness test and the flat-top creepage regulation need the true creepage, which only the
        # roller's speed gives; a reference estimated from the wheel reads ~0 creepage while the wheel rolls.
        self.creep_known = p.reference == "roller"
        self.f11_n = ctx.creep_stiffness_n if self.creep_known else 0.0
        self.gain_nm_bar = LowPass(
            p.gain_tau_s,
            ctx.brake_torque_per_bar_nm if ctx.brake_torque_per_bar_nm > 0 else p.torque_per_bar_prior_nm,
        )

    def _enter(self, mode: AdhesionMode) -> None:
        if mode != self.mode:
            self.mode = mode
            self.t_mode_s = 0.0

    def update(self, state: RigState, demand_bar: float) -> ControllerOutput:
        p = self.params
        dt = state.dt_s
        if not state.valid:
            # Hold what was last commanded; the loop's watchdogs decide about the safe state.
            return ControllerOutput(self.last_cmd_bar, True, {"mode": float(self.mode), "valid": 0.0})
        # observed_adhesion_force_n(self.ctx, state) with its effective_wheel_mass_kg(ctx) taken from reset
        f_raw = state.brake_torque_nm / self.ctx.wheel_radius_m + self.m_w_kg * state.wheel_accel_mps2
        f_n = self.force.update(f_raw, dt)
        v_ref = self.ref.update(state, f_n)
        self.v_ref_mps = v_ref
        slide_mps = self.slide.update(v_ref - state.wheel_speed_mps, dt)
        creepage = slide_mps / v_ref if v_ref > p.min_speed_mps else 0.0
        # The knee test needs the creepage's trend, not its encoder noise: a slower filter.
        creepage_slow = self.creep_slow.update(creepage, dt)
        pk = self.peak_creepage
        pk_floor = 1e-5 if pk < 1e-5 else pk  # max(pk, 1e-5), written out (per cycle)
        self.x_knee = creepage_slow / pk_floor
        # Stiffness test: how far the contact is from linear (σ ≈ 1 on the steep part, 0.1–0.3 at the top).
        if self.stiff_reset_pending and abs(slide_mps) < p.stiffness_reset_slide_mps:
            # The wheel rolls again after a slide: the 20 ms filter would carry the slide's creepage for
            # ~80 ms more and σ read 'top of the curve' right when a patch has passed. Start it afresh.
            self.creep_stiff.value = creepage
            self.stiff_reset_pending = False
        creepage_stiff = self.creep_stiff.update(creepage, dt)
        # The roller's speed reads older than the wheel's: a decelerating wheelset that rolls shows
        # roller_age_s × |a| of slide, as much as the true slide of the steep part. Take it out for the test.
        a_roller = self.accel.update(state.roller_accel_mps2, dt)
        bias = -p.roller_age_s * a_roller / v_ref if v_ref > p.min_speed_mps else 0.0
        # The stack's creepage at zero force (less the roller's age bias), before the first slide: an
        # offset that is not the contact's and would make σ and the low-speed creepage test read the top.
        if (
            p.creep_offset_force_n > 0.0
            and self.slides == 0
            and v_ref > p.min_speed_mps
            and -p.creep_offset_force_n < f_n < p.creep_offset_force_n
        ):
            off = self.creep_offset_filter.update(creepage - bias, dt)
            if off < 0.0:  # min(max(off, 0), creep_offset_max)
                off = 0.0
            if off > p.creep_offset_max:
                off = p.creep_offset_max
            self.creep_offset = off
        off_xi = 0.0
        if (
            self.drops > 0 or not p.creep_offset_after_drop
        ) and p.min_speed_mps < v_ref < p.creep_offset_max_speed_mps:
            off_xi = self.creep_offset
        x_low = (creepage_slow - off_xi) / pk_floor
        # a slide reads hundreds: past the top is all it says
        self.x_slow.update(1.0 if x_low > 1.0 else x_low, dt)
        if self.f11_n > 0.0:
            xi_true = creepage_stiff - bias - off_xi
            floor = p.stiffness_creepage_floor
            if floor > xi_true:  # max(xi_true, floor)
                xi_true = floor
            denom = self.f11_n * xi_true
            self.stiffness = 0.5 * f_n / denom if denom > 0.0 else math.nan
            self.sigma_over = (
                v_ref >= p.stiffness_min_speed_mps
                and self.stiffness > p.stiffness_max_valid
                and self.peak_creepage * v_ref >= p.stiffness_over_valid_min_slide_mps
            )
            if (
                not math.isfinite(self.stiffness)
                or v_ref < p.stiffness_min_speed_mps
                or self.stiffness > p.stiffness_max_valid
            ):
                self.stiffness = math.nan  # the creepage is lost in the encoders' noise: σ is unknown
            else:
                s = self.stiffness
                self.sigma_slow = self.sigma_filter.update(2.0 if s > 2.0 else s, dt)  # min(s, 2.0)
        # Forget a learned peak creepage slowly (towards the prior): after a low-adhesion patch the peak is
        # back at larger creepage, and only a larger estimate lets the probing climb fast again.
        relax = 1.0 - math.exp(-dt / p.peak_creepage_memory_s)
        self.xi_learned += relax * (p.peak_creepage_prior - self.xi_learned)
        lo, hi = p.peak_creepage_bounds
        if not math.isfinite(self.v_learned) and v_ref > 10.0 * p.min_speed_mps:
            self.v_learned = v_ref  # the prior holds at the speed the brake is applied at
        if not math.isfinite(self.v_learned):
            v_scale = 1.0
        else:
            v_min = p.min_speed_mps
            v_scale = (self.v_learned / (v_min if v_min > v_ref else v_ref)) ** p.peak_creepage_speed_exponent
        pk = self.xi_learned * v_scale
        if lo > pk:  # min(max(pk, lo), hi)
            pk = lo
        if hi < pk:
            pk = hi
        self.peak_creepage = pk
        if (
            state.pressure_bar > p.gain_min_bar
            and state.brake_torque_nm > 0.0
            and (v_ref >= p.min_speed_mps or not p.low_speed_hold_trim)
        ):
            self.gain_nm_bar.update(state.brake_torque_nm / state.pressure_bar, dt)
        gain = self.gain_nm_bar.value
        if gain < 0.5:  # max(gain, 0.5)
            gain = 0.5

        if demand_bar <= 0.0:
            self.low_latched = False
        if demand_bar <= 0.0 or v_ref < p.min_speed_mps or self.low_latched:
            # Not braking, or too slow for creepage to mean anything. On a rail that has made the wheel
            # slide, the full demand would lock it for the stop's last few centimetres (0.5-1.2 s of a
            # sliding wheel at μ0 0.07-0.03: a flat on the test wheel); the rail still carries what the
            # regulator last judged it carries, so the brake holds the torque of F* instead, never less than
            # ``low_speed_floor_bar`` (the roller must still come to rest). Where nothing slid, the demand passes.
            # That torque can still lock the wheel on very low rail (μ0 0.02): a lock beginning lets the brake
            # go until the wheel turns again, and lowers F* (``low_speed_release_ratio``).
            wanted = demand_bar
            held = self.slides > 0 or (p.low_speed_hold_after_knee and self.limited)
            if demand_bar > 0.0 and p.low_speed_release_ratio > 0.0:
                w = state.wheel_speed_mps
                if self.low_lock:
                    if w >= p.low_speed_reapply_ratio * v_ref:
                        self.low_lock = False
                elif v_ref > p.low_speed_release_min_mps and w < p.low_speed_release_ratio * v_ref:
                    self.low_lock = True
                    self.slides += 1
                    f_ref = self.f_target_n
                    if not math.isfinite(f_ref):
                        f_ref = self.window.peak_since(state.t_s - self.window.window_s)[0]
                    finite = math.isfinite(f_ref) and f_ref > 0.0
                    self.f_target_n = p.low_speed_backoff * f_ref if finite else 0.0
            else:
                self.low_lock = False
            if self.low_lock:
                wanted = 0.0
            elif demand_bar > 0.0 and held and math.isfinite(self.f_target_n):
                hold_bar = self.f_target_n * self.ctx.wheel_radius_m / gain
                self.low_latched = p.low_speed_hold_latch
                if p.low_speed_hold_trim:
                    hold_bar += self.trim_bar
                wanted = min(demand_bar, max(hold_bar, p.low_speed_floor_bar))
            self._enter(_FOLLOW)
            if not (held and p.low_speed_hold_trim):
                self.trim_bar = 0.0
            cmd = self.valve.command(wanted, dt)
            self.last_cmd_bar = cmd
            self.last_wanted_bar = wanted
            return ControllerOutput(cmd, self.low_lock, self._internals(f_n, slide_mps, v_ref, demand_bar))

        trip_creepage = p.trip_creepage
        if p.trip_peak_multiple > 0.0:
            capped = p.trip_peak_multiple * self.peak_creepage
            if capped < trip_creepage:  # min(trip_creepage, capped)
                trip_creepage = capped
        trip_mps = p.trip_slide_min_mps
        x = trip_creepage * v_ref
        if x > trip_mps:  # max(trip_slide_min_mps, x)
            trip_mps = x
        if slide_mps < p.onset_fraction * trip_mps:
            self.t_onset_s = state.t_s
            self.sigma_before.append(self.stiffness)
            self.torque_before.append(state.brake_torque_nm)
        self.window.push(state.t_s, f_n, creepage)
        self.t_mode_s += dt
        self.t_since_slide_s += dt
        self.t_since_probe_s += dt

        a_rel = state.wheel_accel_mps2 - state.roller_accel_mps2
        if self.recovering and (slide_mps < p.recover_fraction * trip_mps or a_rel < -p.refall_accel_mps2):
            self.recovering = False
        stuck = self.recovering and self.t_mode_s > p.recover_timeout_s and a_rel <= 0.0
        if self.mode != _DUMP and slide_mps > trip_mps and (not self.recovering or stuck):
            # Fell over the peak: the largest force since the slide began is the peak of the curve.
            f_peak, xi_peak = self.window.peak_since(self.t_onset_s - p.onset_lookback_s, p.peak_plateau)
            if not math.isfinite(f_peak):
                f_peak, xi_peak = f_n, creepage
            # Adhesion drop or over-braking? A wheel that was on the steep part of its curve when the slide
            # began (σ high) did not climb over a peak: the rail under it lost adhesion. Then the force seen
            # so far says nothing about the new curve's peak, and nothing must be learned from it.
            # σ ~30 ms before the onset: the filtered creepage already rises as the slide starts
            # and only if the brake was not being applied harder then (a climb through the curve also reads
            # stiff until it falls over the top: that is over-braking, whose peak is real)
            sigma_onset = self.sigma_before[0] if self.sigma_before else math.nan
            tb = self.torque_before
            steady = bool(tb) and tb[-1] <= tb[0] * (1.0 + p.drop_torque_rise) + p.drop_torque_rise_min_nm
            self.sigma_at_slide = sigma_onset
            self.slide_was_drop = (
                self.f11_n > 0.0 and math.isfinite(sigma_onset) and sigma_onset > p.drop_stiffness and steady
            )
            if self.slide_was_drop:
                self.drops += 1
                self.trend_rate_per_s = 0.0
                self.trend_last_fall_per_s = 0.0
                self.trend_peak = (math.nan, 0.0)
                self.f_before_drop_n = f_peak
                self.f_peak_n = math.inf
                self.stiffness_at_peak = math.inf
            else:
                self.learned_before = (self.f_peak_n, self.xi_learned, self.v_learned, self.stiffness_at_peak)
                self.xi_learned = min(max(xi_peak, lo), hi)
                self.v_learned = v_ref
                self.peak_creepage = self.xi_learned
                self.f_peak_n = f_peak
                if self.f11_n > 0.0:
                    self.stiffness_at_peak = 0.5 * f_peak / (self.f11_n * max(xi_peak, 1e-7))
                self._learn_trend(state.t_s, f_peak)
            trending = self.trend_rate_per_s < 0.0 and not self.slide_was_drop
            self.f_target_n = (p.trend_backoff if trending else p.backoff) * f_peak
            self.slides += 1
            if self.probing:
                # the probe found the top (a slide): the learned peak just taken there is real
                self.probe_interval_s = min(
                    p.probe_interval_growth * self.probe_interval_s, p.probe_interval_max_s
                )
            elif self.slide_was_drop:
                self.probe_interval_s = p.probe_interval_s
            self.probing = False
            self.climbing = False
            self.climb_pending = False
            self.t_since_probe_s = 0.0
            self.vented = False
            self.dump_force_sum = 0.0
            self.dump_force_n = 0
            self.dump_force_max = -math.inf
            self.exit_pushed = False
            # (a wheel that never rolled again, tripped anew, shows no peak: nothing to compare a push with)
            self.push_ref_n = math.inf if self.recovering else f_peak
            self.t_since_slide_s = 0.0
            self.refilled = False
            self.lead_pending = False
            self._enter(_DUMP)
        elif self.mode == _DUMP:
            if self.t_mode_s > p.slide_force_after_s:
                self.dump_force_sum += f_n
                self.dump_force_n += 1
                if f_n > self.dump_force_max:
                    self.dump_force_max = f_n
            # Re-apply once the slide is gone, or will be gone before the valve can act (dead time + lag).
            soon = a_rel > 0.0 and slide_mps < a_rel * p.reapply_lead_s
            recovered = slide_mps < p.recover_fraction * trip_mps or soon
            if recovered or self.t_mode_s > p.max_dump_s:
                if (
                    not self.slide_was_drop
                    and self.dump_force_n > 0
                    and self.dump_force_sum / self.dump_force_n < p.slide_force_drop * self.f_peak_n
                ):
                    # Taken for over-braking (the brake was being applied harder), but the sliding wheel was
                    # pushed by a small part of the 'peak': on the same rail a slide keeps ~half of it. The rail
                    # lost adhesion under a rising brake (a drop during the demand ramp): unlearn that peak.
                    self.slide_was_drop = True
                    self.drops += 1
                    self.trend_rate_per_s = 0.0
                    self.trend_last_fall_per_s = 0.0
                    self.trend_peak = (math.nan, 0.0)
                    self.f_before_drop_n = self.f_peak_n
                    self.f_peak_n, self.xi_learned, self.v_learned, self.stiffness_at_peak = (
                        self.learned_before
                    )
                if self.slide_was_drop and self.dump_force_n > 0:
                    # the force the rail under a dumped wheel pushed it with after a drop: the patch's (least)
                    f_low = self.dump_force_sum / self.dump_force_n
                    if f_low < self.f_low_rail_n:
                        self.f_low_rail_n = f_low if f_low > 0.0 else 0.0
                if not recovered or self.slide_was_drop:
                    # re-apply from the force the rail was seen to carry (after a drop the old one is void)
                    self.f_target_n = p.backoff * max(f_n, 0.0)
                    f_before = self.f_before_drop_n
                    if (
                        self.slide_was_drop
                        and p.drop_return_seen > 0.0
                        and math.isfinite(f_before)
                        and f_n >= p.drop_return_seen * f_before
                    ):
                        # The wheel spinning back up is pushed by most of what the rail carried before the
                        # drop (a sliding wheel is pushed by less than the peak): the patch has passed. Refill
                        # to the force carried before it now, not once σ reads steep after the refill began.
                        self.f_target_n = max(self.f_target_n, p.drop_return * f_before)
                        self.f_before_drop_n = math.nan
                self._exit_push()
                if (
                    self.slide_was_drop
                    and p.drop_climb
                    and self.f11_n > 0.0
                    and v_ref < p.probe_max_speed_mps
                ):
                    # After a drop the new rail's peak is unknown, and where σ cannot read the steep part
                    # (small forces at low speed) nothing else would raise F* faster than the +60 %/s of
                    # the far-below-the-peak probe: climb as after a probe the force followed, until the
                    # rail says stop (a slide, which teaches its peak, or the creepage knee). It starts once
                    # the creepage filter has let go of the slide (it reads past the knee until then).
                    self.climb_pending = True
                self.recovering = True
                # (after a deep slide only: a shallow one, answered by a partial dump, leaves little to forget)
                self.stiff_reset_pending = p.stiffness_reset_slide_mps > 0.0 and self.vented
                self._enter(_TRACK)
        elif self.mode == _FOLLOW and (
            (
                creepage_slow > p.knee * self.peak_creepage
                and p.knee * self.peak_creepage * v_ref >= p.follow_knee_min_slide_mps
            )
            or (
                p.follow_sigma_knee > 0.0
                and state.pressure_bar > p.follow_min_bar
                and math.isfinite(self.stiffness)
                and self.stiffness < p.follow_sigma_knee
            )
        ):
            # Near the expected peak already on the first application: stop following the demand here
            # (never from a target at or below 0 N: F* moves by factors, so it could not climb from there).
            self.f_target_n = f_n if f_n > 1.0 else 1.0  # max(f_n, 1.0)
            self.limited = True
            self._enter(_TRACK)

        falling = self.trend_rate_per_s < 0.0 and state.t_s < self.trend_until_s  # _trending(t_s)
        if self.mode != _FOLLOW and falling:
            # Adhesion falling at the rate the last slides showed: F* and the known peak follow it down (during
            # a dump too: the re-application target) rather than wait for the next slide to find it lower.
            fall = math.exp(self.trend_rate_per_s * dt)
            self.f_target_n *= fall
            self.f_peak_n *= fall
        if self.mode == _TRACK:
            if self.recovering and p.exit_push > 0.0 and not self.exit_pushed:
                # the wheel is still coming back: what pushes it is still the rail's sliding force
                if f_n > self.dump_force_max:
                    self.dump_force_max = f_n
                self._exit_push()
            if p.lead_keep_carried > 0.0:
                self._carry(state.t_s, f_n)
            linear = self._linear(f_n)
            if linear and not self.linear and not self.lead_pending:
                self.f_linear_from_n = self.f_target_n
            if linear:
                self.lead_pending = False
            keep_lead = (
                p.stiffness_lead_exit < p.stiffness_linear
                and not linear
                and not self.recovering
                and v_ref >= p.stiffness_lead_exit_min_speed_mps
                and self.stiffness > p.stiffness_lead_exit  # (NaN: not kept)
                and self.drops >= p.lead_keep_after_drops
                and (p.lead_keep_carried <= 0.0 or self.f_target_n < p.lead_keep_carried * self.f_carried_n)
                and (
                    p.lead_keep_below_peak <= 0.0
                    or self.f_target_n < p.lead_keep_below_peak * p.backoff * self.f_peak_n
                )
            )
            if (self.linear or self.lead_pending) and keep_lead:
                # σ dipped under the steep part's threshold but not under the lead's exit: keep the lead for now
                self.lead_pending = True
            elif (self.linear or self.lead_pending) and not linear:
                self.lead_pending = False
                # Leaving the steep part with F* leading: take the lead back so the valve does not overshoot —
                # but only the lead the climb added: a target set before it (0.95 × a peak just learned, the
                # feed-forward of a re-application) stays.
                self.f_target_n = min(self.f_target_n, max(f_n / p.probe_reached, self.f_linear_from_n))
            self.linear = linear
            if linear and math.isfinite(self.f_before_drop_n):
                # Back on a steep curve after a drop (a short patch has passed): go straight back to the
                # force carried before it rather than climb, the valve is the only limit. If the rail is
                # still low, the stiffness test takes the lead back on the way up.
                self.f_target_n = max(self.f_target_n, p.drop_return * self.f_before_drop_n)
                self.f_before_drop_n = math.nan
            elif not self.recovering and self.mode == _TRACK and self.t_since_slide_s > 0.5:
                self.f_before_drop_n = math.nan
            if self.climb_pending and not self.recovering and self.x_knee < p.knee:
                self.climb_pending = False
                # (a known peak: the climb stops at it, ``drop_climb_to_peak``)
                self.climbing = not math.isfinite(self.f_peak_n) or (
                    p.drop_climb_to_peak and self.f_target_n < p.backoff * self.f_peak_n * (1.0 - 1e-9)
                )
            if not self.recovering and f_n >= p.stiffer_refilled * self.f_target_n:
                self.refilled = True
            cap = p.backoff * self.f_peak_n
            below_cap = self.f_target_n < cap
            rate = self._probe_rate(creepage_slow, f_n, dt)
            if (
                not self.linear
                and self.trend_rate_per_s < 0.0
                and state.t_s < self.trend_until_s  # _trending(t_s), re-read: _probe_rate may reset the trend
                and p.trend_no_probe
                and creepage_slow >= p.linear_fraction * self.peak_creepage
            ):
                # a falling trend: probing up on the flat top would only undo the fall F* follows (far below
                # the knee by creepage the rail is not at its top: the fast probe stays)
                rate = min(rate, 0.0)
            self.f_target_n *= 1.0 + rate * dt
            if self.climbing and below_cap and self.f_target_n >= cap:
                # a climb after a drop with a peak still known (``drop_climb_to_peak``) ends at that peak
                self.f_target_n = cap
                self.climbing = False
            if self.linear and below_cap:
                # The steep-part climb stops at the known peak (re-application after a slide); going on
                # above it takes the stiffness test again at that force (``_probe_rate``).
                self.f_target_n = min(self.f_target_n, cap)
            self._periodic_probe(f_n, dt, state.t_s)
            if p.creep_fall > 0.0:
                self._creep_fall(f_n, creepage, dt)
            if (
                p.patch_cap_after_drops > 0
                and self.drops >= p.patch_cap_after_drops
                and self.f_low_rail_n < math.inf
            ):
                # a rail of repeated patches: no more brake than the wheel survives meeting the next one with
                cap_n = self.f_low_rail_n + self.m_w_kg * v_ref / p.patch_cap_time_s
                if self.f_target_n > cap_n:
                    self.f_target_n = cap_n

        if self.mode == _DUMP:
            # Over-braking by a little (the wheel just fell over the top) needs the torque only a little below
            # what the contact carries, not a vent: the sliding force near the peak is most of the peak, so
            # the wheel comes back at a part of F* and the caliper has less to refill. An adhesion drop, or a
            # slide that grows on, is vented.
            partial = (
                p.partial_dump > 0.0
                and not self.slide_was_drop
                and slide_mps < p.deep_slide_multiple * trip_mps
                and self.t_mode_s < p.partial_dump_max_s
                and math.isfinite(self.f_target_n)
            )
            if partial:
                r = self.ctx.wheel_radius_m
                wanted = max(p.partial_dump * self.f_target_n * r / gain, 0.0)
                wanted = min(wanted, demand_bar)
            else:
                wanted = 0.0
                self.vented = True
            self.trim_bar = 0.0
        elif self.mode == _FOLLOW:
            wanted = demand_bar
        else:
            # T* = F*·r − J_w·a/r (a ≈ the roller's deceleration: the wheel follows it while it rolls).
            t_target = self.f_target_n * self.ctx.wheel_radius_m - self.m_w_kg * state.roller_accel_mps2 * (
                self.ctx.wheel_radius_m
            )
            base_bar = t_target / gain
            err_bar = (t_target - state.brake_torque_nm) / gain
            made_bar = self.last_cmd_bar
            lw = self.last_wanted_bar
            if p.trim_pulsed_mean and self.valve.vent_below_bar <= lw < self.valve.min_bar:
                made_bar = lw  # the pulses' mean (``ValveShaper``), not the pulse now
            settled = abs(state.pressure_bar - made_bar) < p.trim_settled_bar
            if settled and base_bar + self.trim_bar < demand_bar:
                self.trim_bar += err_bar * dt / p.torque_trim_tau_s
                trim = self.trim_bar
                trim = trim if trim < 1.0 else 1.0  # min(1.0, trim)
                self.trim_bar = trim if trim > -1.0 else -1.0  # max(-1.0, ...)
            x = base_bar + self.trim_bar
            if x < 0.0:  # max(x, 0.0)
                x = 0.0
            wanted = x if x < demand_bar else demand_bar  # min(demand_bar, x)
            if wanted >= demand_bar - 1e-9 and self.f_target_n > 4.0 * (1.0 if f_n < 1.0 else f_n):
                # The target runs away above what the demand delivers: keep it meaningful.
                self.f_target_n = 4.0 * max(f_n, 1.0)
        cmd = self.valve.command(wanted, dt)
        self.last_cmd_bar = cmd
        self.last_wanted_bar = wanted
        active = self.mode != _FOLLOW and wanted < demand_bar - 1e-9
        return ControllerOutput(cmd, bool(active), self._internals(f_n, slide_mps, v_ref, wanted))

    def _creep_ref(self, v_ref_mps: float) -> float:
        """Creepage aimed at on the flat top (fraction of ξ*): nearer the peak where its slide velocity ξ*·V
        stands well above the encoders' noise (dry rail, high speed), ``creep_ref`` where it does not."""
        p = self.params
        if p.creep_ref_max <= p.creep_ref:
            return p.creep_ref
        slide_peak = self.peak_creepage * v_ref_mps
        x = 1.0 - p.creep_ref_margin_mps / max(slide_peak, 1e-6)
        return min(max(x, p.creep_ref), p.creep_ref_max)

    def _periodic_probe(self, f_n: float, dt: float, t_s: float) -> None:
        """Ask the rail now and then whether it carries more than the learned peak (see ``probe_interval_s``)."""
        p = self.params
        if p.probe_interval_s <= 0.0:
            return
        f_from, f_peak_from = self.probe_from
        if self.probing:
            self.t_probe_s += dt
            if f_n >= (1.0 + p.probe_margin) * f_peak_from:
                # The force followed past the learned peak: that peak was not the rail's (a patch's, or the
                # speed has moved it). Forget it and climb like the demand would, until the rail says stop.
                self.probing = False
                self._forget_peak()
            elif (
                self.t_probe_s > p.probe_timeout_s
                or self.x_knee > p.knee
                or (math.isfinite(self.stiffness) and self.stiffness < p.follow_sigma_knee)
            ):
                # The force cannot follow, the creepage is at the knee, or σ reads the top (as it stops the
                # first application): the top. Back to where F* was, before the wheel falls over.
                self.probing = False
                self.f_target_n, self.f_peak_n = f_from, f_peak_from
                self.probe_interval_s = min(
                    p.probe_interval_growth * self.probe_interval_s, p.probe_interval_max_s
                )
                self.t_since_probe_s = 0.0
            return
        # σ over 50 ms, and readable now (below 3 m/s the creepage is lost in the noise, and what is left of
        # the stop is too short for a probe that the rail answers by a slide to pay)
        # σ is not read this slow: a creepage that stays far under the learned peak's says the contact is not
        # at that peak (``probe_low_speed_creep``)
        low_speed_far = (
            p.probe_low_speed_creep > 0.0
            and self.v_ref_mps < p.stiffness_min_speed_mps
            and self.x_slow.value < p.probe_low_speed_creep
            # not where the learned peak is made by 1-bar pulses: the creepage reads their ripple there
            and self.f_peak_n * self.ctx.wheel_radius_m
            > self.ctx.valve_min_bar * max(self.gain_nm_bar.value, 0.5)
        )
        sigma_ambiguous = low_speed_far or (
            math.isfinite(self.stiffness) and p.probe_sigma_top <= self.sigma_slow <= p.stiffness_linear
        )
        # where the peak's slide velocity stands above the noise the creepage regulation reads the top; a
        # creepage far under the learned peak's (under ``probe_creep_far`` of it) says the rail is not at it
        creep_unreadable = (
            low_speed_far
            or self.peak_creepage * self.v_ref_mps < p.probe_creep_readable_mps
            or self.x_knee < p.probe_creep_far
        )
        if (
            self.v_ref_mps < p.probe_max_speed_mps
            and self.v_ref_mps >= p.probe_min_speed_mps
            and not self.recovering
            and not self.linear
            and not self.climbing
            and not self._trending(t_s)
            and sigma_ambiguous
            and creep_unreadable
            and math.isfinite(self.f_peak_n)
            and math.isfinite(self.f_target_n)
            and self.f_target_n >= p.backoff * self.f_peak_n * (1.0 - 1e-9)
            and f_n >= p.probe_reached * self.f_target_n
            and self.x_knee < p.knee
            and self.t_since_slide_s >= self.probe_interval_s
            and self.t_since_probe_s >= self.probe_interval_s
        ):
            self._start_probe()

    def _creep_fall(self, f_n: float, creepage: float, dt: float) -> None:
        """The rail carries more: at the learned peak the creepage fell at the same force (``creep_fall``)."""
        p = self.params
        c = self.creep_fast.update(creepage, dt)
        f = self.force_fast.update(f_n, dt)
        f_t = self.f_target_n
        at_peak = (
            self.creep_known  # a reference speed from the wheel reads ~0 creepage while it rolls
            and self.v_ref_mps >= p.creep_fall_min_speed_mps
            and not self.recovering
            and not self.probing
            and not self.climbing
            and not self.linear  # σ reads the steep part: the stiffness test climbs (and stops at the top)
            and self.t_since_slide_s >= p.creep_fall_after_slide_s
            and math.isfinite(self.f_peak_n)
            and math.isfinite(f_t)
            and f_t >= p.backoff * self.f_peak_n * (1.0 - 1e-9)
            and abs(f_n - f_t) < p.creep_fall_band * f_t
        )
        if not at_peak:
            self.creep_at_peak.reset()
            self.force_at_peak.reset()
            return
        c_ref = self.creep_at_peak.update(c, dt)
        f_ref = self.force_at_peak.update(f, dt)
        # where F* is made by 1-bar pulses the creepage at the top swings with their ripple: a deeper fall
        pulsed = f_t * self.ctx.wheel_radius_m <= self.ctx.valve_min_bar * max(self.gain_nm_bar.value, 0.5)
        fall = p.creep_fall_pulsed if pulsed else p.creep_fall
        if c_ref > 0.0 and c < fall * c_ref and f >= (1.0 - p.creep_fall_force_tol) * f_ref:
            # The same force at a much smaller creepage: a stiffer curve, better rail. Forget the peak and climb
            # as after a probe the force followed (a slide or the knee ends the climb and teaches the new peak).
            self.creep_falls += 1
            self.creep_at_peak.reset()
            self.force_at_peak.reset()
            self._forget_peak()

    def _exit_push(self) -> None:
        """The rail pushes the sliding wheel back up with far more than it was thought to carry (``exit_push``)."""
        p = self.params
        if p.exit_push <= 0.0 or self.exit_pushed:
            return
        push = self.dump_force_max
        f_ref = self.push_ref_n  # the largest force seen before the slide (a drop's, or the peak learned)
        if math.isfinite(f_ref) and push > p.exit_push * f_ref and push > f_ref + p.exit_push_min_n:
            # The sliding wheel is pushed back up by far more than the rail it slid on carries at its peak: it
            # has left that rail (a patch) for one that carries more. Forget the patch's peak; refill to what
            # this rail was seen to push with, and climb from there.
            self.exit_pushed = True
            self.exit_pushes += 1
            if p.exit_push_climb:
                self._forget_peak()
            else:
                self.f_peak_n = push  # what this rail was seen to carry, at least
                self.stiffness_at_peak = math.inf
                self.trend_rate_per_s = 0.0
            self.f_before_drop_n = math.nan
            target = p.backoff * push
            if not (self.f_target_n >= target):  # also where F* is not finite
                self.f_target_n = target

    def _forget_peak(self) -> None:
        """The learned peak was not the rail's (a probe's force followed past it, or the creepage fell at the same
        force): forget it and climb as the demand would, until a slide or the knee teaches the new one."""
        p = self.params
        self.climbing = True
        self.probe_interval_s = p.probe_interval_s
        self.t_since_probe_s = 0.0
        self.trend_rate_per_s = 0.0
        self.f_peak_n = math.inf
        self.stiffness_at_peak = math.inf
        self.xi_learned = p.peak_creepage_prior
        self.v_learned = math.nan

    def _start_probe(self) -> None:
        self.probing = True
        self.probes += 1
        self.t_probe_s = 0.0
        self.probe_from = (self.f_target_n, self.f_peak_n)
        self.f_peak_n = math.inf  # no cap while the probe ramps

    def _trending(self, t_s: float) -> bool:
        return self.trend_rate_per_s < 0.0 and t_s < self.trend_until_s

    def _learn_trend(self, t_s: float, f_peak_n: float) -> None:
        """A learned peak below the one learned shortly before: adhesion is falling, at this rate."""
        p = self.params
        f_prev, t_prev = self.trend_peak
        dt = t_s - t_prev
        self.trend_rate_per_s = 0.0
        rate = 0.0
        if (
            p.trend_window_s > 0.0
            and math.isfinite(f_prev)
            and f_prev > 0.0
            and f_peak_n > 0.0
            and 0.0 < dt < p.trend_window_s
        ):
            fall_rate = math.log(f_peak_n / f_prev) / dt
            if f_peak_n < f_prev * (1.0 - p.trend_min_fall) and fall_rate < -p.trend_min_rate_per_s:
                rate = max(fall_rate, -p.trend_rate_max_per_s)
        if rate < 0.0 and self.trend_last_fall_per_s < 0.0:
            # two falls in a row (not one low patch among higher rail): a trend, at the slower of the two rates
            self.trend_rate_per_s = 0.5 * (rate + self.trend_last_fall_per_s)
            self.trend_until_s = t_s + p.trend_hold * dt
        self.trend_last_fall_per_s = rate
        self.trend_peak = (f_peak_n, t_s)

    def _carry(self, t_s: float, f_n: float) -> None:
        """The largest observed force over the last ``lead_carried_window_s`` (in tenths of it) → ``f_carried_n``."""
        p = self.params
        w = p.lead_carried_window_s
        b = self.carried_buckets
        # f_carried_n is kept as the running max of the buckets (only raised here), taken afresh only when a
        # bucket leaves the window: the same value as max() over the buckets every cycle, without the scan
        carried = f_n if not b or f_n > self.f_carried_n else self.f_carried_n
        if b and t_s - b[-1][0] < 0.1 * w:
            if f_n > b[-1][1]:
                b[-1] = (b[-1][0], f_n)
        else:
            b.append((t_s, f_n))
        if t_s - b[0][0] > w:  # a bucket left the window: the max of those left, afresh
            while b and t_s - b[0][0] > w:
                b.popleft()
            carried = max(v for _, v in b)
        self.f_carried_n = carried

    def _linear(self, f_n: float) -> bool:
        """On the steep part of the curve (stiffness test), with a meaningful force."""
        return (
            not self.recovering
            and (
                (math.isfinite(self.stiffness) and self.stiffness > self.params.stiffness_linear)
                or (self.sigma_over and self.params.stiffness_over_valid_linear)
            )
            and f_n > 0.0
        )

    def _probe_rate(self, creepage: float, f_n: float, dt: float) -> float:
        """Relative rate (1/s) at which F* moves: the peak tracker's step along the creep-force curve.

        On the steep part (stiffness test: σ = F̂/(f11·ξ) high) more torque surely buys more force: climb as
        fast as the valve follows, letting F* lead the observed force. A known peak force F* is then already
        above is stale (a low-adhesion patch has ended): it is forgotten. Past the knee (creepage near the
        learned peak creepage) the gradient dF/dξ is small and the cliff is near: back away. In between, climb
        at a medium rate up to the peak force last observed, then only slowly (the peak drifts as speed falls).
        Without a creep stiffness, the steep part is told by the creepage alone (under ``linear_fraction`` of
        the learned peak creepage) and above a known peak only after ``quiet_s`` without a slide.
        """
        p = self.params
        if self.recovering:
            return 0.0
        if self.probing:
            return p.probe_ramp_per_s
        if self.climbing and not self.linear:
            if creepage / max(self.peak_creepage, 1e-5) > p.knee:
                self.climbing = False
                return -p.knee_backoff_per_s
            if f_n < self.f_target_n * (1.0 - p.probe_climb_lag):
                return 0.0
            return p.probe_climb_per_s
        if self.linear:
            sig = self.stiffness if math.isfinite(self.stiffness) else p.stiffness_full_lead
            lead = p.linear_lead_max * min(
                max((sig - p.stiffness_linear) / (p.stiffness_full_lead - p.stiffness_linear), 0.0),
                1.0,
            )
            if f_n < self.f_target_n * min(p.probe_reached, 1.0 / (1.0 + lead)):
                return 0.0
            at_known_peak = self.f_target_n >= p.backoff * self.f_peak_n * (1.0 - 1e-9)
            if not at_known_peak:
                self.t_stiffer_s = 0.0
                return p.probe_linear_per_s
            # (counted while the contact reads steep at the known peak)
            settled = abs(f_n - self.f_target_n) < p.stiffer_settled_band * self.f_target_n
            if p.stiffer_settled_band > 0.0 and settled:
                self.t_settled_s += dt
            else:
                self.t_settled_s = 0.0
            timer = p.stiffer_after_slide_s if self.slide_was_drop else p.stiffer_after_overbraking_s
            refill_over = self.refilled or self.slide_was_drop or not p.stiffer_after_refill
            waited = (self.t_since_slide_s > timer and refill_over) or (
                p.stiffer_settled_band > 0.0
                and self.t_settled_s >= p.stiffer_settled_s
                and self.t_since_slide_s > p.stiffer_after_slide_s
            )
            steep = self.stiffness > p.stiffness_linear or (self.sigma_over and p.stiffness_over_valid_linear)
            if f_n >= p.stiffer_reached * self.f_target_n and steep and waited:
                self.t_stiffer_s += dt
            else:
                self.t_stiffer_s = 0.0
            if self.t_stiffer_s > p.stiffer_hold_s:
                # At the force of the known peak the contact is much stiffer than it was at that peak: the
                # curve has changed (a low-adhesion patch has ended). Forget the peak and climb.
                self.t_stiffer_s = 0.0
                self.trend_rate_per_s = 0.0
                self.f_peak_n = math.inf
                self.xi_learned = p.peak_creepage_prior
                self.v_learned = math.nan
                return p.probe_linear_per_s
        # Adhesion falling under a steady force: the contact slides towards the top of its (new, lower)
        # curve and σ falls. Back off with it before the wheel falls over, at a rate growing with the gap.
        if (
            p.sigma_top > 0.0  # 0 = off: σ_slow < 0 (noise) must not divide by it
            and self.f11_n > 0.0
            and self.sigma_slow < p.sigma_top
            and self.t_since_slide_s > p.sigma_top_after_s
        ):
            return -p.sigma_top_rate_per_s * (p.sigma_top - self.sigma_slow) / p.sigma_top
        if f_n < p.probe_reached * self.f_target_n:
            return 0.0
        x = creepage / max(self.peak_creepage, 1e-5)
        if x > p.knee:
            return -p.knee_backoff_per_s
        below_known_peak = self.f_target_n < p.backoff * self.f_peak_n
        quiet = self.f11_n <= 0.0 and self.t_since_slide_s > p.quiet_s
        if x < p.linear_fraction and (below_known_peak or quiet):
            return p.probe_fast_per_s
        if below_known_peak:
            return p.probe_medium_per_s
        if not self.creep_known:
            return p.probe_slow_per_s
        gain = p.creep_regulation_per_s
        x_ref = self._creep_ref(self.v_ref_mps)
        slide_peak = self.peak_creepage * self.v_ref_mps
        if (
            p.creep_dry_min_mu > 0.0
            and slide_peak >= p.creep_dry_slide_mps
            and self.f_peak_n >= 2.0 * p.creep_dry_min_mu * self.ctx.normal_force_n > 0.0
        ):
            # dry rail at speed: the creepage reads the top well, aim nearer it and get there sooner
            gain = p.creep_regulation_dry_per_s
            x_dry = 1.0 - p.creep_ref_margin_mps / slide_peak
            x_ref = min(max(x_dry, x_ref), p.creep_ref_max_dry)
        rate = gain * (x_ref - x)
        return min(max(rate, -p.knee_backoff_per_s), p.probe_medium_per_s)

    def _internals(self, f_n: float, slide_mps: float, v_ref: float, wanted_bar: float) -> dict[str, float]:
        return {
            "mode": float(self.mode),
            "force_est_n": f_n,
            "force_target_n": self.f_target_n if math.isfinite(self.f_target_n) else -1.0,
            "slide_mps": slide_mps,
            "v_ref_mps": v_ref,
            "peak_creepage": self.peak_creepage,
            "creepage_to_peak": self.x_knee,
            "trend_rate_per_s": self.trend_rate_per_s,
            "torque_per_bar_nm": float(self.gain_nm_bar.value),
            "trim_bar": self.trim_bar,
            "wanted_bar": wanted_bar,
            "slides": float(self.slides),
            "drops": float(self.drops),
            "probes": float(self.probes),
            "creep_falls": float(self.creep_falls),
            "exit_pushes": float(self.exit_pushes),
            "sigma_slow": self.sigma_slow if math.isfinite(self.sigma_slow) else -1.0,
            "sigma_at_slide": self.sigma_at_slide if math.isfinite(self.sigma_at_slide) else -1.0,
            "probing": float(self.probing) + 2.0 * float(self.climbing),
            "stiffness": self.stiffness if math.isfinite(self.stiffness) else -1.0,
            "linear": float(self.linear),
            "f_peak_n": self.f_peak_n if math.isfinite(self.f_peak_n) else -1.0,
            "stiffness_at_peak": self.stiffness_at_peak if math.isfinite(self.stiffness_at_peak) else -1.0,
        }
