"""The run log's writer process: ``python -m rigctl.runlog.child``, started by ``RunLog(process=True)``.

Why a process: encoding JSON and writing MCAP chunks is ~2.5 µs of CPU per message, ~7 messages per simulated
ms; in the control process that CPU is taken from the loop (one GIL). Here it runs on the other core.

Protocol on stdin: messages framed as a 4-byte little-endian length and a marshalled (or pickled) list
(``writer._pack``). The first is the config
(the inherited file descriptor, chunk size, compression, flush period); then lists of queued items (the
``RunLog`` item tuples, frames flattened); an empty message means "finish the file and exit". End of file
without it means the parent died: what is complete is flushed and the file is left without a footer, as a
killed in-process writer would leave it. Status lines on stdout: ``flushed N`` (``/rig/state`` messages on
disk) after every flush, ``error TEXT`` once, ``done MESSAGES CPU_S DROPPED`` at the end.

Trust: the pipe comes from the parent that started us (marshal and pickle are only ever read from it).
"""

from __future__ import annotations

import os
import select
import signal
import struct
import sys
import time
from collections import deque
from typing import IO, Any

from rigctl.runlog.writer import _DiskFullFile, _Encoder, _error_text, unpack


class _Pipe:
    """Length-prefixed messages from a file descriptor, with a timeout."""

    def __init__(self, fd: int) -> None:
        self.fd = fd
        self.buf = bytearray()

    def _fill(self, need: int, deadline: float | None) -> bool:
        while len(self.buf) < need:
            if deadline is not None:
                left = max(0.0, deadline - time.monotonic())
                if not select.select([self.fd], [], [], left)[0]:
                    return False
            chunk = os.read(self.fd, 1 << 20)
            if not chunk:
                raise EOFError
            self.buf += chunk
        return True

    def read(self, deadline: float | None) -> bytes | None:
        """The next message's payload, None at the deadline; EOFError when the parent closed the pipe."""
        if not self._fill(4, deadline):
            return None
        (n,) = struct.unpack_from("<I", self.buf)
        if not self._fill(4 + n, None):
            return None
        payload = bytes(self.buf[4 : 4 + n])
        del self.buf[: 4 + n]
        return payload


def main() -> int:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent handles the operator's Ctrl-C and closes us
    out = sys.stdout

    def status(line: str) -> None:
        try:
            out.write(line + "\n")
            out.flush()
        except (OSError, ValueError):
            pass

    pipe = _Pipe(sys.stdin.fileno())
    first = pipe.read(None)
    assert first is not None
    config: dict[str, Any] = unpack(first)[0]
    file: IO[bytes] = os.fdopen(config["fd"], "wb")
    limit = config.get("disk_full_after_bytes")
    stream: IO[bytes] = file if limit is None else _DiskFullFile(file, limit)  # type: ignore[assignment]
    cpu0 = time.process_time()
    reported_error = False
    enc = _Encoder(
        stream,
        chunk_size=config["chunk_size"],
        compression=config["compression"],
        flush_s=config["flush_s"],
        library=config["library"],
        on_flush=lambda n: status(f"flushed {n}"),
    )
    queue: deque[tuple[Any, ...]] = deque()
    finished = False
    try:
        while True:
            # wake up for the next flush (never spinning: at least 5 ms), or just wait once writing failed
            deadline = None if enc.error is not None else enc.last_flush + max(enc.flush_s, 0.005)
            payload = pipe.read(deadline)
            if payload is None:  # nothing came for a flush period: put what we have on disk
                if enc.error is None:
                    try:
                        enc.maybe_flush()
                    except Exception as exc:
                        enc.error = exc
            elif not payload:
                finished = True
                break
            else:
                queue.extend(unpack(payload))
                enc.drain(queue)
            if enc.error is not None and not reported_error:
                reported_error = True
                status(f"error {_error_text(enc.error)}")
    except EOFError:
        pass
    if finished:
        enc.finish()
    else:
        enc.abandon()
    if enc.error is not None and not reported_error:
        status(f"error {_error_text(enc.error)}")
    status(f"done {enc.messages_written} {time.process_time() - cpu0:.6f} {enc.dropped}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
