"""Frames between the host and the firmware, over two FIFOs, with a timeout on every exchange.

The firmware (``pil/pil_main.c`` of the bundle) opens ``pil.in`` and ``pil.out`` in its working
folder: in QEMU by Arm semihosting (SYS_OPEN/SYS_READ/SYS_WRITE, which block the emulated core
until the host answers, so the loop is in lockstep), on a host build by C stdio. Frames are
little-endian with an Adler-32 checksum (layout in pil_main.c and docs/pil.md). A firmware that
does not answer within ``timeout`` seconds, exits, or answers a malformed frame ends the run with
a one-line :class:`PILError`; the process is killed, so a PIL run never hangs.
"""
from __future__ import annotations

import os
import select
import struct
import subprocess
import time
import zlib
from pathlib import Path

import numpy as np

from ..problem import SimulationError

MAGIC_Q, MAGIC_R = 0x31515046, 0x31525046          # "FPQ1", "FPR1"
INIT, STEP, END = 1, 2, 3
KINDS = {INIT: "ftsmc_init", STEP: "step", END: "the end of the run"}
TIMEOUT = 10.0            # s per exchange (--timeout)
STARTUP = 60.0            # s for the firmware to boot and answer the first frame


class PILError(SimulationError):
    """The firmware did not answer, exited, or answered a malformed frame (one line, exit 2)."""


class Link:
    """One firmware process (``cmd``, run in ``folder``) and its two FIFOs."""

    def __init__(self, cmd: list[str], folder: Path, real: str, name: str, timeout: float = TIMEOUT):
        self.folder, self.name, self.timeout = Path(folder), name, float(timeout)
        self.real = np.float32 if real == "float" else np.float64
        self.fmt = "f" if real == "float" else "d"
        for fifo in ("pil.in", "pil.out"):
            path = self.folder / fifo
            path.unlink(missing_ok=True)
            os.mkfifo(path)
        # both ends opened read-write here: neither open blocks, and neither sees an EOF while
        # the firmware is between opens; a firmware that dies is noticed by poll()
        self._w = os.open(self.folder / "pil.in", os.O_RDWR)
        self._r = os.open(self.folder / "pil.out", os.O_RDWR | os.O_NONBLOCK)
        self.log = self.folder / f"{name}.log"
        with open(self.log, "wb") as log:
            self.proc = subprocess.Popen(cmd, cwd=self.folder, stdin=subprocess.DEVNULL, stdout=log,
                                         stderr=subprocess.STDOUT)
        self.first = True

    # --- frames ----------------------------------------------------------------------------
    def request(self, kind: int, seq: int, values=()) -> tuple[int, int, np.ndarray]:
        """Send one frame and wait for its answer: (rc, aux, reals)."""
        payload = np.asarray(values, dtype=self.real).astype(f"<{self.fmt}", copy=False).tobytes()
        head = struct.pack("<4I", MAGIC_Q, kind, seq, len(payload)) + payload
        os.write(self._w, head + struct.pack("<I", zlib.adler32(head)))
        what = f"{KINDS[kind]} {seq}" if kind == STEP else KINDS[kind]
        limit = STARTUP if self.first else self.timeout
        deadline = time.monotonic() + limit
        head = self._read(24, deadline, what, limit)
        magic, rkind, rseq, rc, aux, nbytes = struct.unpack("<6I", head)
        if magic != MAGIC_R or rkind != kind or rseq != seq or nbytes > 1 << 20:
            raise PILError(f"{self.name}: malformed answer to {what} (magic {magic:#x}, kind {rkind}, seq {rseq})")
        body = self._read(nbytes + 4, deadline, what, limit)
        if struct.unpack("<I", body[-4:])[0] != zlib.adler32(body[:-4], zlib.adler32(head)):
            raise PILError(f"{self.name}: checksum of the answer to {what} does not match")
        self.first = False
        rc = rc - (1 << 32) if rc >= 1 << 31 else rc
        vals = np.frombuffer(body[:-4], dtype=f"<{self.fmt}").astype(float)
        return rc, aux, vals

    def _read(self, n: int, deadline: float, what: str, limit: float) -> bytes:
        buf = bytearray()
        while len(buf) < n:
            left = deadline - time.monotonic()
            if left <= 0:
                raise PILError(f"{self.name} did not answer {what} within {limit:g} s (timeout per exchange, "
                               f"--timeout); it was stopped")
            ready, _, _ = select.select([self._r], [], [], min(left, 0.2))
            if ready:
                try:
                    buf += os.read(self._r, n - len(buf))
                except BlockingIOError:
                    pass
            elif self.proc.poll() is not None:
                raise PILError(f"{self.name} exited with status {self.proc.returncode} before answering {what}"
                               f"{self._tail()}")
        return bytes(buf)

    def _tail(self) -> str:
        try:
            lines = [x for x in self.log.read_text(errors="replace").splitlines() if x.strip()]
        except OSError:
            return ""
        return f": {lines[-1][:200]}" if lines else ""

    def finish(self, timeout: float = 10.0) -> int:
        """Wait for the firmware to exit after END; its exit status."""
        try:
            return self.proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            raise PILError(f"{self.name} did not exit within {timeout:g} s after the end of the run") from None

    def close(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()
        for fd in (self._w, self._r):
            try:
                os.close(fd)
            except OSError:
                pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False
