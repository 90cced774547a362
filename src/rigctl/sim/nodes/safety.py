"""Safety relay / e-stop chain controller: latches the e-stop and watches RIGCTL's heartbeat.

Causes (the DBC's source bits): an e-stop button (a scenario ``estop`` fault presses it), the guard (not
simulated: always closed), RIGCTL's ``EstopRequest``, and the watchdog — RIGCTL's heartbeat lost after it had
been seen once (before the first heartbeat the chain waits for a controller, it does not trip). While latched,
the chain removes the drive's torque and vents the valve in hardware (the plant applies both).

The latch resets when every cause is gone and RIGCTL reports State IDLE with no EstopRequest: the DBC has no
reset message, so a controller starting a new run (IDLE) is the reset, like the reset button on the rig.
SAFETY_ESTOP is cyclic and also sent at once when EstopActive changes (GenMsgSendType CyclicAndOnChange).
"""

from __future__ import annotations

from typing import Any

from rigctl.sim.nodes.base import ERR_FAULT, NodeContext, Signals, SimNode, TxSchedule

RIGCTL_STATE_IDLE = 0


class SafetyNode(SimNode):
    dbc_name = "SAFETY"
    target = "safety"

    def __init__(self, ctx: NodeContext) -> None:
        super().__init__(ctx)
        self.button_pressed = False
        self.latched = False
        self.src_button = False
        self.src_rigctl = False
        self.src_watchdog = False
        self._armed = False

    def press(self) -> None:
        self.button_pressed = True

    def release(self) -> None:
        self.button_pressed = False

    def update(self, k: int, t_s: float) -> bool:
        """Evaluate the chain at frame ``k`` (time ``t_s``); True while the e-stop is latched. A change is
        published with the frame that ends this model step (``k + 1``)."""
        if t_s < self.boot_t_s:
            return self.latched  # booting: the chain is open (latched since the reboot)
        hb_s = self.rigctl_hb_last_s  # rigctl_alive(t_s), inlined (every frame)
        alive = hb_s is not None and t_s - hb_s <= self._hb_limit_s
        if alive:
            self._armed = True
        watchdog = self._armed and not alive
        request = alive and self.rigctl_estop_request
        was = self.latched
        if self.button_pressed or watchdog or request:
            self.latched = True
            self.src_button |= self.button_pressed
            self.src_watchdog |= watchdog
            self.src_rigctl |= request
        elif self.latched and alive and self.rigctl_state == RIGCTL_STATE_IDLE:
            self.latched = False
            self.src_button = self.src_rigctl = self.src_watchdog = False
        if self.latched != was:
            self.send_now("SAFETY_ESTOP", k + 1)
        return self.latched

    def on_reboot(self, t_s: float) -> None:
        # A safety controller comes up in the safe state: latched, no controller seen since boot. It resets as
        # any latch does (RIGCTL heartbeat with State IDLE).
        self.latched = True
        self.src_watchdog = True
        self._armed = False

    def signals(self, tx: TxSchedule, t_s: float, truth: Any) -> Signals:
        return {
            "EstopActive": 1 if self.latched else 0,
            "SrcButton": 1 if self.src_button else 0,
            "SrcGuard": 0,
            "SrcRigctl": 1 if self.src_rigctl else 0,
            "SrcWatchdog": 1 if self.src_watchdog else 0,
        }

    def state_and_errors(self, t_s: float) -> tuple[int, int]:
        state, errors = super().state_and_errors(t_s)
        if self.latched:
            errors |= ERR_FAULT
        return state, errors
