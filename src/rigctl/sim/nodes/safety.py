"""Safety relay / e-stop chain controller: latches the e-stop, watches RIGCTL's heartbeat, owns the exhaust.

Causes (the DBC's source bits): an e-stop button (a scenario ``estop`` fault presses it), the guard (not
simulated: always closed), RIGCTL's ``EstopRequest``, and the watchdog — RIGCTL's heartbeat lost after it had
been seen once (before the first heartbeat the chain waits for a controller, it does not trip). While latched,
the chain stops the drive (category 1, the drive node's SS1), cuts the valve's output and opens its own exhaust
valve, which dumps the caliper to atmosphere independently of the proportional valve (``ExhaustOpen``; the plant vents the caliper
even with the valve's spool stuck high), as a pneumatic rig's safety circuit does.

The latch resets only on ``RIGCTL_ESTOP_RESET`` (a new counter value: a repeated frame is the same request)
and only when every cause is gone (button released, RIGCTL's heartbeat alive without ``EstopRequest``) and the
roller is at rest by the chain's own standstill monitor (roller surface speed below
:data:`RESET_MAX_SPEED_MPS`); a refused request sets ``ResetRefused`` until the next accepted one or a new
latch. SAFETY_ESTOP is cyclic and also sent at once when it changes (GenMsgSendType CyclicAndOnChange).
"""

from __future__ import annotations

from typing import Any

from rigctl.sim.nodes.base import ERR_FAULT, NodeContext, Signals, SimNode, TxSchedule

RESET_MAX_SPEED_MPS = 0.05
"""The chain's standstill monitor: a reset is accepted only with the roller surface slower than this."""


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
        self.reset_refused = False
        self._armed = False
        self._reset_pending = False
        self._reset_counter: int | None = None
        self.resets_accepted = 0

    def press(self) -> None:
        self.button_pressed = True

    def release(self) -> None:
        self.button_pressed = False

    def on_command(self, name: str, signals: Signals, t_s: float) -> None:
        if t_s < self.boot_t_s or name != "RIGCTL_ESTOP_RESET" or not signals.get("Reset", 0):
            return
        counter = int(signals.get("Counter", -1))
        if counter != self._reset_counter:  # a repeated counter is the same request again
            self._reset_counter = counter
            self._reset_pending = True

    def update(self, k: int, t_s: float, roller_speed_mps: float = 0.0) -> bool:
        """Evaluate the chain at frame ``k`` (time ``t_s``, roller surface speed from the chain's own
        standstill monitor); True while the e-stop is latched. A change is published with the frame that ends
        this model step (``k + 1``)."""
        if t_s < self.boot_t_s:
            return self.latched  # booting: the chain is open (latched since the reboot)
        hb_s = self.rigctl_hb_last_s  # rigctl_alive(t_s), inlined (every frame)
        alive = hb_s is not None and t_s - hb_s <= self._hb_limit_s
        if alive:
            self._armed = True
        watchdog = self._armed and not alive
        request = alive and self.rigctl_estop_request
        was = self.latched, self.reset_refused
        if self.button_pressed or watchdog or request:
            if not self.latched:
                self.reset_refused = False
            self.latched = True
            self.src_button |= self.button_pressed
            self.src_watchdog |= watchdog
            self.src_rigctl |= request
        if self._reset_pending:
            self._reset_pending = False
            if self.latched:
                causes = self.button_pressed or not alive or self.rigctl_estop_request
                if causes or not abs(roller_speed_mps) < RESET_MAX_SPEED_MPS:
                    self.reset_refused = True
                else:
                    self.latched = self.reset_refused = False
                    self.src_button = self.src_rigctl = self.src_watchdog = False
                    self.resets_accepted += 1
        if (self.latched, self.reset_refused) != was:
            self.send_now("SAFETY_ESTOP", k + 1)
        return self.latched

    def on_reboot(self, t_s: float) -> None:
        # A safety controller comes up in the safe state: latched, no controller seen since boot. It resets as
        # any latch does (RIGCTL_ESTOP_RESET, causes gone, rig at rest).
        self.latched = True
        self.src_watchdog = True
        self.reset_refused = False
        self._armed = False
        self._reset_pending = False
        self._reset_counter = None

    def signals(self, tx: TxSchedule, t_s: float, truth: Any) -> Signals:
        return {
            "EstopActive": 1 if self.latched else 0,
            "SrcButton": 1 if self.src_button else 0,
            "SrcGuard": 0,
            "SrcRigctl": 1 if self.src_rigctl else 0,
            "SrcWatchdog": 1 if self.src_watchdog else 0,
            "ExhaustOpen": 1 if self.latched else 0,
            "ResetRefused": 1 if self.reset_refused else 0,
        }

    def state_and_errors(self, t_s: float) -> tuple[int, int]:
        state, errors = super().state_and_errors(t_s)
        if self.latched:
            errors |= ERR_FAULT
        return state, errors
