"""Encoder driver: wrap-around of count and node timestamp, speed estimation at speed and at low speed,
standstill, node reboot, direction."""

from __future__ import annotations

import math

import numpy as np
import pytest
from drivers_backend import Backend, wheel_count

from rigctl.can.config import EncoderEstimatorConfig
from rigctl.can.dbc import counts_per_rev, load_dbc
from rigctl.drivers.encoder import IncrementalEncoder
from rigctl.drivers.hardware import RigHardware

CPR = 65536


def feed(
    backend: Backend,
    hw_enc_name: str,
    omegas: list[float],
    *,
    t0: float = 0.0,
    count0: int = 0,
    ts0_us: int = 0,
    dt: float = 0.001,
    hw: RigHardware | None = None,
) -> list[float]:
    """Send one frame per ``dt`` with the true angle integrated from ``omegas``; returns true angles."""
    angle = count0 / CPR * 2 * math.pi
    out = []
    for k, w in enumerate(omegas):
        angle += w * dt
        t = t0 + (k + 1) * dt
        ts = (ts0_us + round((k + 1) * dt * 1e6)) % (1 << 24)
        backend.send(hw_enc_name, t, Count=wheel_count(angle), TimestampUs=ts)
        if hw is not None:
            hw.read(t)
        out.append(angle)
    return out


def test_counts_per_rev_from_dbc() -> None:
    db = load_dbc()
    assert counts_per_rev(db, "WHEEL_ENC") == CPR
    assert counts_per_rev(db, "ROLLER_ENC") == 2 * CPR


def test_speed_at_paper_speed_resolves_0p1_percent(backend: Backend) -> None:
    hw = backend.hardware()
    omega = 6.21 / 0.092  # 50 km/h full scale at rig scale, wheel r = 0.092 m
    rng = np.random.default_rng(1)
    angle = rng.uniform(0, 2 * math.pi)
    errs = []
    for k in range(40):
        angle += omega * 0.001
        ts = round((k + 1) * 1000 + rng.uniform(-0.5, 0.5))  # latch-time quantisation
        backend.send("WHEEL_ENC", k * 0.001, Count=wheel_count(angle), TimestampUs=ts)
        r = hw.read(k * 0.001)
        if k >= 5:
            errs.append(r.wheel.omega_radps / omega - 1)
    assert r.wheel.valid and r.wheel.direction == 1
    assert r.wheel.window_s == pytest.approx(0.004, abs=1.5e-6)
    assert max(abs(e) for e in errs) < 0.0005  # well inside 0.1 % creepage


def test_count_and_timestamp_wrap(backend: Backend) -> None:
    hw = backend.hardware()
    omega = 100.0
    count0 = (1 << 32) - 20_000  # wraps within 20 frames
    ts0 = (1 << 24) - 5_500  # node clock wraps too
    angles = []
    angle = count0 / CPR * 2 * math.pi
    for k in range(30):
        angle += omega * 0.001
        angles.append(angle)
        backend.send(
            "WHEEL_ENC", k * 0.001, Count=wheel_count(angle), TimestampUs=(ts0 + (k + 1) * 1000) % (1 << 24)
        )
        r = hw.read(k * 0.001)
    assert r.wheel.count < 100_000  # it did wrap
    assert r.wheel.resets == 0
    assert r.wheel.angle_rad == pytest.approx(angles[-1] - angles[0], abs=2 * 2 * math.pi / CPR)
    assert r.wheel.omega_radps == pytest.approx(omega, rel=1e-3)


def test_reverse_direction(backend: Backend) -> None:
    hw = backend.hardware()
    feed(backend, "WHEEL_ENC", [-20.0] * 10, dt=0.001, count0=1000)
    r = hw.read(0.01)
    assert r.wheel.direction == -1 and r.wheel.omega_radps == pytest.approx(-20.0, rel=2e-3)
    assert r.wheel.angle_rad < 0


def test_roller_speed_and_distance(backend: Backend) -> None:
    hw = backend.hardware()
    angle = 0.0
    for k in range(50):
        angle += 69.0 * 0.002  # 12.42 m/s at R = 0.18 m
        backend.send("ROLLER_ENC", k * 0.002, Count=wheel_count(angle, 2 * CPR), TimestampUs=(k + 1) * 2000)
    r = hw.read(0.1).roller
    assert r.omega_radps == pytest.approx(69.0, rel=2e-4) and r.valid
    assert r.angle_rad * 0.18 == pytest.approx((angle - 69.0 * 0.002) * 0.18, abs=1e-4)


@pytest.mark.parametrize("omega", [0.05, 0.3, 2.0])
def test_low_speed_estimate(backend: Backend, omega: float) -> None:
    """Down to 0.05 rad/s (0.5 count/ms, 5 mm/s at the wheel): within the stated noise bound."""
    hw = backend.hardware()
    n = 300
    feed(backend, "WHEEL_ENC", [omega] * n)
    r = hw.read(n * 0.001)
    assert r.wheel.valid
    counts_in_window = abs(omega) * r.wheel.window_s * CPR / (2 * math.pi)
    cfg = EncoderEstimatorConfig()
    assert counts_in_window >= min(cfg.min_counts - 1, omega * cfg.max_window_s * CPR / (2 * math.pi) - 1)
    # error bound: one count over the window's counts
    assert r.wheel.omega_radps == pytest.approx(omega, rel=1.0 / max(counts_in_window, 1) + 1e-3)


def test_standstill_reads_zero_within_max_window(backend: Backend) -> None:
    hw = backend.hardware()
    feed(backend, "WHEEL_ENC", [50.0] * 20 + [0.0] * 120)
    r = hw.read(0.14)
    assert r.wheel.omega_radps == 0.0 and r.wheel.direction == 0 and r.wheel.valid


def test_wheel_lock_decays_fast() -> None:
    """A wheel that locks at speed reads below 1 count/ms (0.1 rad/s) 2 ms later."""
    db = load_dbc()
    enc = IncrementalEncoder(db, "WHEEL_ENC", radius_m=0.092)
    m = db.get_message_by_name("WHEEL_ENC")
    import can

    angle = 0.0
    base = {s.name: 0 for s in m.signals}
    for k in range(60):
        if k < 30:
            angle += 67.0 * 0.001
        sig = dict(base, Count=wheel_count(angle), TimestampUs=(k + 1) * 1000, Counter=k % 16)
        enc.handle(
            can.Message(arbitration_id=m.frame_id, data=m.encode(sig), is_extended_id=False), k * 0.001
        )
        if k == 29:
            assert enc.reading(k * 0.001).omega_radps == pytest.approx(67.0, rel=1e-3)
        if k >= 31:
            assert 0.0 <= enc.reading(k * 0.001).omega_radps < 2 * math.pi / CPR / 0.001 + 1e-9


def test_node_reboot_restarts_history_without_spike(backend: Backend) -> None:
    hw = backend.hardware()
    feed(backend, "WHEEL_ENC", [30.0] * 20, count0=5_000_000, hw=hw)
    before = hw.read(0.02).wheel
    # node reboots: count and clock restart from 0, counter restarts; 5 ms without frames
    backend.counters["WHEEL_ENC"] = -1
    feed(backend, "WHEEL_ENC", [30.0] * 10, t0=0.025, count0=0, ts0_us=0, hw=hw)
    r = hw.read(0.03).wheel
    assert r.resets == 1 and r.counter_errors >= 1
    assert r.omega_radps == pytest.approx(30.0, rel=2e-3)  # no spike from the count jump
    assert r.angle_rad == pytest.approx(before.angle_rad + 15 * 0.030, abs=0.01)


def test_status_bits_invalidate(backend: Backend) -> None:
    hw = backend.hardware()
    feed(backend, "WHEEL_ENC", [10.0] * 5)
    backend.send("WHEEL_ENC", 0.006, Count=wheel_count(0.06), TimestampUs=6000, SignalFault=1)
    r = hw.read(0.006)
    assert r.wheel.signal_fault and not r.wheel.valid


def _walk_estimate(enc: IncrementalEncoder) -> tuple[float, float]:
    """The estimator's window search done the plain way (every sample, newest to oldest), as specified."""
    if enc._size < 2:
        return math.nan, 0.0
    cfg, t, c, n, h = enc.cfg, enc._t, enc._c, enc._n, enc._head
    dt, dc = 0.0, 0
    for i in range(1, enc._size):
        j = (h - i) % n
        dt, dc = t[h] - t[j], c[h] - c[j]
        if dt >= cfg.max_window_s or (dt >= cfg.min_window_s and abs(dc) >= cfg.min_counts):
            break
    if dt <= 0.0:
        return math.nan, 0.0
    omega = dc * enc._rad_per_count / dt
    since = t[h] - enc._t_change_s
    if since > 0.0:
        cap = enc._rad_per_count / since
        omega = min(max(omega, -cap), cap)
    return omega, dt


@pytest.mark.parametrize("seed", range(6))
def test_estimate_equals_the_plain_window_walk(seed: int) -> None:
    """The skip over unchanged counts and the bisection give exactly the walk's result: random motion with
    standstills, creeping, reversals, node reboots, late and repeated frames, and a short window config."""
    import can

    db = load_dbc()
    m = db.get_message_by_name("WHEEL_ENC")
    rng = np.random.default_rng(seed)
    cfg = EncoderEstimatorConfig(min_window_s=0.003, min_counts=int(rng.integers(1, 40)), max_window_s=0.05)
    enc = IncrementalEncoder(db, "WHEEL_ENC", radius_m=0.092, cfg=cfg if seed % 2 else None)
    base = {s.name: 0 for s in m.signals}
    count, ts_us, t, counter = int(rng.integers(0, 1 << 32)), int(rng.integers(0, 1 << 24)), 0.0, 0
    mode = "still"
    for _ in range(3000):
        if rng.random() < 0.02:
            mode = str(rng.choice(["still", "creep", "run", "reverse"]))
        step = {
            "still": 0,
            "creep": int(rng.random() < 0.2),
            "run": int(rng.integers(20, 400)),
            "reverse": -int(rng.integers(0, 3)),
        }[mode]
        dt_us = 1000 + int(rng.integers(-3, 4))
        if rng.random() < 0.01:
            count, ts_us = int(rng.integers(0, 1000)), 0  # node reboot
        if rng.random() < 0.01:
            dt_us *= int(rng.integers(2, 40))  # lost frames
        count = (count + step) % (1 << 32)
        ts_us = (ts_us + dt_us) % (1 << 24)
        t += dt_us * 1e-6
        counter = (counter + (0 if rng.random() < 0.005 else 1)) % 16  # now and then a repeated counter
        sig = dict(base, Count=count, TimestampUs=ts_us, Counter=counter)
        enc.handle(can.Message(arbitration_id=m.frame_id, data=m.encode(sig), is_extended_id=False), t)
        ours, ref = enc.estimate(), _walk_estimate(enc)
        assert ours == ref or (math.isnan(ours[0]) and math.isnan(ref[0]) and ours[1] == ref[1]), (ours, ref)
    assert enc.resets > 0


def _drive_encoder(enc: IncrementalEncoder, counts: list[int], dt: float = 0.001) -> list[float]:
    """Feed ``counts`` one frame per ``dt``; returns each reading's ``accel_peak_mps2``."""
    import can

    m = load_dbc().get_message_by_name("WHEEL_ENC")
    base = {s.name: 0 for s in m.signals}
    peaks = []
    for k, c in enumerate(counts):
        sig = dict(base, Count=c % (1 << 32), TimestampUs=round((k + 1) * dt * 1e6), Counter=k % 16)
        enc.handle(can.Message(arbitration_id=m.frame_id, data=m.encode(sig), is_extended_id=False), k * dt)
        peaks.append(enc.reading(k * dt).accel_peak_mps2)
    return peaks


def test_frame_acceleration_sees_a_spike_and_noise_not_a_smooth_motion() -> None:
    """The driver's per-frame acceleration (second difference of the counts beyond quantisation): a smooth
    motion at 300 m/s² on the wheel (more than a locking wheel) reads at most that; one frame 1000 counts off,
    or a count jittering by tens of counts, reads far above the rig's physics (~420 m/s² on the wheel)."""
    db = load_dbc()
    rad = 2 * math.pi / CPR
    a_radps2 = 300.0 / 0.092
    smooth = [math.floor((20.0 * t + 0.5 * a_radps2 * t * t) / rad) for t in np.arange(1, 80) * 0.001]
    assert max(_drive_encoder(IncrementalEncoder(db, "WHEEL_ENC", radius_m=0.092), smooth)) <= 300.0
    spiked = list(smooth)
    spiked[40] += 1000
    assert max(_drive_encoder(IncrementalEncoder(db, "WHEEL_ENC", radius_m=0.092), spiked)) > 5000.0
    rng = np.random.default_rng(1)
    noisy = [c + int(rng.normal(0.0, 50.0)) if 30 <= k < 40 else c for k, c in enumerate(smooth)]
    peaks = _drive_encoder(IncrementalEncoder(db, "WHEEL_ENC", radius_m=0.092), noisy)
    assert max(peaks[:30]) <= 300.0 and max(peaks[30:40]) > 420.0


def test_surface_speed_is_omega_times_the_rig_configs_radius() -> None:
    """One truth for SI speeds: the encoder driver turns ω into m/s with the rolling radius of the rig
    config's geometry (RigHardware's ``geometry``), and everything above reads ``speed_mps``."""
    import can

    from rigctl.model.params import GeometryParams
    from rigctl.sim.bus import open_virtual_pair

    db = load_dbc()
    other, bus = open_virtual_pair()
    try:
        hw = RigHardware(bus, dbc=db, geometry=GeometryParams(wheel_radius_m=0.1, roller_radius_m=0.25))
        assert (hw.wheel.radius_m, hw.roller.radius_m) == (0.1, 0.25)
        m = db.get_message_by_name("WHEEL_ENC")
        base = {s.name: 0 for s in m.signals}
        angle = 0.0
        for k in range(40):
            angle += 50.0 * 0.001
            sig = dict(base, Count=wheel_count(angle), TimestampUs=(k + 1) * 1000, Counter=k % 16)
            hw.wheel.handle(
                can.Message(arbitration_id=m.frame_id, data=m.encode(sig), is_extended_id=False), k * 0.001
            )
        r = hw.wheel.reading(0.04)
        assert r.omega_radps == pytest.approx(50.0, rel=1e-3)
        assert r.speed_mps == r.omega_radps * 0.1
        hw.close()
    finally:
        other.shutdown()
    with pytest.raises(ValueError, match="radius"):
        IncrementalEncoder(db, "WHEEL_ENC", radius_m=0.0)


def _first_over(peaks: list[float], start: int, limit: float) -> int:
    return next((k - start for k in range(start, len(peaks)) if peaks[k] > limit), len(peaks))


def test_the_wheels_acceleration_change_check_passes_physical_steps_and_sees_noise_sooner() -> None:
    """``accel_change_check`` (the wheel's driver) holds the acceleration's frame-to-frame change to the
    limit too. Physical steps pass: a wheel that locks from 0.9 × the limit's deceleration (the counts stop
    at once), and a creep force that drops at once (the acceleration steps by 0.9 × the limit). A noise
    burst of σ 50 counts at standstill against a heavy axle's 640 m/s² (22.5 t): seen within 3 frames in 93 %
    of 300 seeded bursts, against 82 % on the second difference alone (the one check before)."""
    db = load_dbc()
    rad = 2 * math.pi / CPR
    limit = 640.0
    a = 0.9 * limit / 0.092  # rad/s²
    t = np.arange(1, 60) * 0.001
    t_lock = 0.0305  # decelerating at 0.9 × the limit until it stands, mid-frame: then held by the brake
    w0 = a * t_lock
    locking = [math.floor((w0 * min(x, t_lock) - 0.5 * a * min(x, t_lock) ** 2) / rad) for x in t]
    stepping = [math.floor((5.0 * x + (0.5 * a * (x - 0.03) ** 2 if x > 0.03 else 0.0)) / rad) for x in t]
    for counts in (locking, stepping):
        peaks = _drive_encoder(
            IncrementalEncoder(db, "WHEEL_ENC", radius_m=0.092, accel_change_check=True), counts
        )
        assert max(peaks) <= limit, max(peaks)
    seen: dict[bool, int] = {}
    for check in (False, True):
        within = 0
        for seed in range(300):
            rng = np.random.default_rng(seed)
            noisy = [1000 + (int(rng.normal(0.0, 50.0)) if k >= 30 else 0) for k in range(45)]
            enc = IncrementalEncoder(db, "WHEEL_ENC", radius_m=0.092, accel_change_check=check)
            within += _first_over(_drive_encoder(enc, noisy), 30, limit) <= 3
        seen[check] = within
    assert seen[True] >= 0.92 * 300 and seen[False] < 0.85 * 300, seen


def test_status_bits_each_reach_the_reading(backend: Backend) -> None:
    """Every combination of the three status bits, and clear again: each reading's flags are the frame's
    bits (the clear frame's shared tuple, seventh speed pass, included)."""
    import itertools

    hw = backend.hardware()
    feed(backend, "WHEEL_ENC", [10.0] * 5, hw=hw)
    t, angle = 0.005, 0.05
    for bits in [*itertools.product((0, 1), repeat=3), (0, 0, 0)]:
        t += 0.001
        angle += 0.01
        sf, ce, ov = bits
        backend.send(
            "WHEEL_ENC", t, Count=wheel_count(angle), TimestampUs=round(t * 1e6), SignalFault=sf, CountError=ce,
            Overspeed=ov,
        )  # fmt: skip
        r = hw.read(t).wheel
        assert (r.signal_fault, r.count_error, r.overspeed) == (bool(sf), bool(ce), bool(ov))
        assert r.valid is not any(bits)
