"""The plant's shortcuts give what the plain code gives: the lazy truth and the live state, the inlined
piston, the batched noise, the one-call drain and send, the drivers' one-call poll."""

from __future__ import annotations

import dataclasses
import random

import can
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from sim_helpers import DB

from rigctl.config import load_rig_config
from rigctl.model.caliper import PistonState, piston_step
from rigctl.model.friction import make_law
from rigctl.model.plant import PlantInputs
from rigctl.model.stepper import LiveState, RealtimeStepper
from rigctl.sim.bus import LeanVirtualBus, unique_channel
from rigctl.sim.nodes import (
    AmplifierCalibration,
    ForceBeamNode,
    NodeContext,
    RollerEncoderNode,
    SimNode,
    WheelEncoderNode,
)

RIG = load_rig_config()
LIVE_FIELDS = [
    f.name for f in dataclasses.fields(RealtimeStepper(RIG.plant, 96.0, make_law("fingberg", 0.4)).live)
]


def _braking_inputs(k: int) -> PlantInputs:
    return PlantInputs(
        pressure_cmd_bar=0.0 if k < 50 else 4.5, roller_drive_torque_nm=20.0 if k < 30 else 0.0
    )


def test_advance_then_truth_equals_step_and_live_equals_the_truth() -> None:
    a = RealtimeStepper(RIG.plant, 96.0, make_law("fingberg", 0.4))
    b = RealtimeStepper(RIG.plant, 96.0, make_law("fingberg", 0.4))
    a.reset(12.0)
    b.reset(12.0)
    for k in range(1500):  # spin, brake into a slide, lock
        inputs = _braking_inputs(k)
        stepped = a.step(inputs)
        b.advance(inputs)
        assert b.truth == stepped
        for name in LIVE_FIELDS:
            assert getattr(b.live, name) == getattr(stepped, name), name
    a.valve.stuck_bar = b.valve.stuck_bar = 2.0  # a frame where the pressure jumps
    assert a.step(PlantInputs(4.5)) == (b.advance(PlantInputs(4.5)), b.truth)[1]


def test_set_law_after_advance_keeps_the_last_frames_truth_under_the_old_law() -> None:
    a = RealtimeStepper(RIG.plant, 96.0, make_law("fingberg", 0.4))
    b = RealtimeStepper(RIG.plant, 96.0, make_law("fingberg", 0.4))
    a.reset(10.0)
    b.reset(10.0)
    stepped = a.step(PlantInputs(3.0))
    b.advance(PlantInputs(3.0))
    b.set_law(make_law("fingberg", 0.1))  # before anyone read the truth
    assert b.truth == stepped
    assert b.step(PlantInputs(3.0)).mu0 == 0.1


@settings(max_examples=300, deadline=None)
@given(
    st.lists(st.floats(-1.0, 9.0), min_size=1, max_size=40),
    st.sampled_from([1e-3, 5e-4, 2e-3]),
)
def test_inlined_piston_equals_caliper_piston_step(pressures: list[float], frame_s: float) -> None:
    stepper = RealtimeStepper(RIG.plant, 96.0, make_law("constant", 0.4), frame_s=frame_s)
    stepper.reset(5.0)
    state = PistonState()
    for p in pressures:
        stepper.valve.stuck_bar = p  # the valve delivers exactly p
        stepper.advance(PlantInputs(p))
        state = piston_step(state, p, frame_s, RIG.plant.caliper)
        assert (stepper._x_m, stepper._fn) == (state.x_m, state.pad_force_n)


def test_node_noise_is_rng_gauss_drawn_in_batches() -> None:
    ctx = NodeContext(dbc=DB, sim=RIG.sim, seed=7, roller_radius_m=0.18, wheel_radius_m=0.04)
    node = WheelEncoderNode(ctx)
    twin = random.Random()
    twin.setstate(node.rng.getstate())
    sigmas = [0.5, 3.0, 1e-3, 250.0] * 200  # more than one batch
    assert [node.gauss(s) for s in sigmas] == [twin.gauss(0.0, s) for s in sigmas]
    # the batches are Random.gauss written out: a pair's second value pending across a batch's end, and one
    # pending before the node's first draw (gauss_next), come out as Random.gauss gives them
    for pending in (None, 0.25, -0.0):
        node, twin = WheelEncoderNode(ctx), random.Random()
        node._normals.clear()
        node.rng.gauss_next = pending  # type: ignore[attr-defined]
        twin.setstate(node.rng.getstate())
        sigmas = [1.0, 2.0, 0.5] * 301  # batches of 256 end mid-pair
        got = [node.gauss(s) for s in sigmas]
        want = [twin.gauss(0.0, s) for s in sigmas]
        assert [repr(x) for x in got] == [repr(x) for x in want]


def _twins(make: type[SimNode]) -> tuple[SimNode, SimNode]:
    ctx = NodeContext(dbc=DB, sim=RIG.sim, seed=11, roller_radius_m=0.18, wheel_radius_m=0.04)
    if make is ForceBeamNode:
        cal = AmplifierCalibration(12.0, 0.001, 2000.0)
        return ForceBeamNode(ctx, cal), ForceBeamNode(ctx, cal)
    return make(ctx), make(ctx)


@settings(max_examples=60, deadline=None)
@given(
    st.sampled_from([WheelEncoderNode, RollerEncoderNode, ForceBeamNode]),
    st.lists(
        st.tuples(st.floats(-1e6, 1e6), st.floats(-800.0, 800.0), st.floats(-2e4, 2e4)),
        min_size=1,
        max_size=30,
    ),
)
def test_final_signals_equal_signals_then_postprocess(
    make: type[SimNode], states: list[tuple[float, ...]]
) -> None:
    fast, plain = _twins(make)
    tx = fast.tx[0]
    for k, (angle, omega, force) in enumerate(states, start=1):
        live = LiveState(omega, omega, angle, angle, omega * 0.18, 2.0, force)
        got = fast.final_signals(tx, k * 1e-3, live)
        want = plain.signals(plain.tx[0], k * 1e-3, live)
        plain.postprocess(plain.tx[0], want)
        assert got == want and [type(v) for v in got.values()] == [type(v) for v in want.values()]


def _pair_with_extra(ch: str, *, single_thread: bool) -> tuple[LeanVirtualBus, LeanVirtualBus, can.BusABC]:
    plant = LeanVirtualBus(channel=ch, preserve_timestamps=True, single_thread=single_thread)
    rigctl = LeanVirtualBus(channel=ch, preserve_timestamps=True, single_thread=single_thread)
    return plant, rigctl, LeanVirtualBus(channel=ch, preserve_timestamps=True)


def _frames(n: int) -> list[can.Message]:
    return [
        can.Message(
            timestamp=0.001 * i, arbitration_id=0x200 + i, data=bytes([i, 2 * i]), is_extended_id=False
        )
        for i in range(n)
    ]


def _recv_all(bus: can.BusABC) -> list[can.Message]:
    out = []
    while (m := bus.recv(0.0)) is not None:
        out.append(m)
    return out


def _as_tuples(msgs: list[can.Message]) -> list[tuple[object, ...]]:
    return [(m.timestamp, m.arbitration_id, bytes(m.data), m.dlc, m.channel, m.is_rx) for m in msgs]


@pytest.mark.parametrize("single_thread", [True, False])
@pytest.mark.parametrize("extra_receiver", [False, True])
def test_send_owned_many_leaves_the_queues_as_one_call_per_frame_does(
    single_thread: bool, extra_receiver: bool
) -> None:
    got = []
    ch = unique_channel("test")
    for many in (False, True):
        plant, rigctl, extra = _pair_with_extra(ch, single_thread=single_thread)
        if not extra_receiver:
            extra.shutdown()
        try:
            frames = _frames(5)
            if many:
                plant.send_owned_many(frames)
            else:
                for f in frames:
                    plant.send_owned_many([f])
            seen = _as_tuples(rigctl.drain_nowait())
            if extra_receiver:
                seen += _as_tuples(_recv_all(extra))
            assert plant.drain_nowait() == []  # never reflected to the sender
            got.append(seen)
        finally:
            for bus in (plant, rigctl, extra):
                bus.shutdown()
    assert got[0] == got[1] and len(got[0]) == (10 if extra_receiver else 5)


@pytest.mark.parametrize("single_thread", [True, False])
def test_drain_nowait_is_recv_zero_until_none_with_filters(single_thread: bool) -> None:
    for filters in (None, [{"can_id": 0x201, "can_mask": 0x7FF}, {"can_id": 0x203, "can_mask": 0x7FF}]):
        results = []
        ch = unique_channel("test")
        for drain in (True, False):
            plant, rigctl, extra = _pair_with_extra(ch, single_thread=single_thread)
            extra.shutdown()
            try:
                rigctl.set_filters(filters)
                for f in _frames(6):
                    plant.send(f)
                if drain:
                    results.append(_as_tuples(rigctl.drain_nowait()))
                else:
                    results.append(_as_tuples(_recv_all(rigctl)))
                assert rigctl.drain_nowait() == [] and rigctl.recv(0.0) is None
            finally:
                plant.shutdown()
                rigctl.shutdown()
        assert results[0] == results[1]
        assert len(results[0]) == (6 if filters is None else 2)
