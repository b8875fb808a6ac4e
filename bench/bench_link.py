"""The serial link under corruption: frames that get through wrong, and commands that get answered.

    .venv/bin/python bench/bench_link.py [--frames N] [--seconds S] [--ber B] [--no-sim]

1. Escapes: N corrupted frames (default 10^6) of random valid messages through the host's decoder
   (``drivers/protocol.py``: COBS, CRC-32C with each message's schema byte). Each frame gets
   Poisson(1) garbled bytes (any value, as a UART framing error leaves), 1 + Poisson(0.5) flipped
   bits at random places, and one in ten also a burst of up to 16 bits; delimiters may be hit too. An escape is an accepted frame that differs from the one sent.
   Baseline, in the same run, under the same error process: the same messages framed as protocol
   version 1 (CRC-16/XMODEM, no schema byte) through a version 1 decoder.
2. Acknowledgements (needs ``make -C firmware simavr``): the firmware in simavr behind a proxy that
   flips each bit with probability B (default 1e-3) both ways, the driver sending a command every
   0.2 s for S seconds (default 30). The share of commands acknowledged and what health said, with
   the link-level resends on, and off (baseline, one write per command) in the same run.

Prints numbers only; nothing here is a test.
"""

from __future__ import annotations

import argparse
import math
import os
import random
import select
import struct
import subprocess
import sys
import threading
import time
import tty
from pathlib import Path

from aroa_bt.drivers import protocol as p

ROOT = Path(__file__).resolve().parents[1]
SIM = ROOT / "firmware" / "build" / "simavr" / "aroa_sim"
ELF = ROOT / "firmware" / "build" / "aroa_rover.elf"


# --- 1. escapes ---------------------------------------------------------------------------------

def random_message(rng: random.Random) -> p.Message:
    kind = rng.randrange(4)
    f32 = lambda: struct.unpack("<f", struct.pack("<f", rng.uniform(-50, 50)))[0]  # noqa: E731
    if kind == 0:
        return p.TelemetryMsg(rng.randrange(65536), rng.randrange(2**32), f32(), f32(), f32(),
                              rng.randrange(1, 7), rng.randrange(65536), rng.randrange(-3000, 3000),
                              rng.randrange(-3000, 3000), tuple(rng.randrange(0, 800) for _ in range(4)),
                              rng.randrange(4096), rng.randrange(256), rng.randrange(256),
                              rng.randrange(-500, 500))
    if kind == 1:
        return p.CommandMsg(rng.randrange(1, 65536), rng.randrange(1, 7), f32(), rng.randrange(2**32))
    if kind == 2:
        return p.Ack(rng.randrange(1, 65536), rng.randrange(7))
    return p.Heartbeat(rng.randrange(2**32))


def _crc16_table() -> list[int]:
    table = []
    for i in range(256):
        c = i << 8
        for _ in range(8):
            c = ((c << 1) ^ 0x1021) & 0xFFFF if c & 0x8000 else (c << 1) & 0xFFFF
        table.append(c)
    return table


_CRC16 = _crc16_table()


def crc16_xmodem(data: bytes) -> int:
    """p.crc16_xmodem, table-driven for speed (checked equal below)."""
    crc = 0
    for b in data:
        crc = ((crc << 8) & 0xFFFF) ^ _CRC16[(crc >> 8) ^ b]
    return crc


def v1_encode(msg_type: int, seq: int, body: bytes) -> bytes:
    payload = struct.pack("<BH", msg_type, seq) + body
    return p.cobs_encode(payload + struct.pack("<H", crc16_xmodem(payload))) + b"\x00"


REACHED_CRC = {"v1": 0, "v2": 0}


def v1_accepts(wire: bytes, sizes: dict[int, int]) -> list[tuple[int, int, bytes]]:
    """Protocol version 1's decoder: COBS, 5..60 bytes, CRC-16/XMODEM, a known type and length."""
    out = []
    for block in wire.split(b"\x00")[:-1]:
        if not block or len(block) > p.MAX_WIRE - 1:
            continue
        try:
            payload = p.cobs_decode(block)
        except p.FrameError:
            continue
        if not 5 <= len(payload) <= p.MAX_PAYLOAD:
            continue
        REACHED_CRC["v1"] += 1
        if crc16_xmodem(payload[:-2]) != int.from_bytes(payload[-2:], "little"):
            continue
        if sizes.get(payload[0]) != len(payload) - 5:
            continue
        out.append((payload[0], payload[1] | payload[2] << 8, payload[3:-2]))
    return out


def v2_accepts(wire: bytes) -> list[tuple[int, int, bytes]]:
    """The host's decoder on each block between delimiters (what FrameReader runs)."""
    out = []
    for block in wire.split(b"\x00")[:-1]:
        if not block:
            continue
        try:
            f = p.decode_payload(block)
        except p.FrameError as exc:
            REACHED_CRC["v2"] += exc.kind == "crc"
            continue
        REACHED_CRC["v2"] += 1
        out.append((f.type, f.seq, f.body))
    return out


def corrupt(wire: bytes, rng: random.Random) -> bytes:
    """A copy of ``wire`` that differs from it (drawn again if the flips cancelled out)."""
    while True:
        out = _flip(wire, rng)
        if out != wire:
            return out


def _poisson(rng: random.Random, lam: float) -> int:
    u, k, prob = rng.random(), 0, math.exp(-lam)
    cum = prob
    while u > cum:
        k += 1
        prob *= lam / k
        cum += prob
    return k


def _flip(wire: bytes, rng: random.Random) -> bytes:
    """Poisson(1) garbled bytes (a UART framing error: any value), then 1 + Poisson(0.5) flipped
    bits, and in one frame of ten a burst of up to 16 bits."""
    out = bytearray(wire)
    nbits = len(out) * 8
    for _ in range(_poisson(rng, 1.0)):
        out[rng.randrange(len(out))] = rng.randrange(256)
    for _ in range(1 + _poisson(rng, 0.5)):
        b = rng.randrange(nbits)
        out[b // 8] ^= 1 << (b % 8)
    if rng.random() < 0.1:
        start = rng.randrange(nbits)
        for b in range(start, min(nbits, start + rng.randrange(1, 17))):
            if rng.random() < 0.5:
                out[b // 8] ^= 1 << (b % 8)
    return bytes(out)


def bench_escapes(n: int, seed: int = 1) -> None:
    rng = random.Random(seed)
    sizes = {t: s.size for t, s in p._BODY.items()}
    assert all(crc16_xmodem(d) == p.crc16_xmodem(d) for d in (b"123456789", bytes(range(60))))
    assert v2_accepts(b"\x00" + p.encode(p.Ack(1, 0), 2)) == [(p.ACK, 2, p.body_of(p.Ack(1, 0))[1])]
    pool = []
    for _ in range(4096):
        msg = random_message(rng)
        seq = rng.randrange(65536)
        msg_type, body = p.body_of(msg)
        pool.append(((msg_type, seq, body), p.encode(msg, seq), v1_encode(msg_type, seq, body)))
    escapes = {"v2": 0, "v1": 0}
    accepted = {"v2": 0, "v1": 0}
    t0 = time.perf_counter()
    for i in range(n):
        sent, wire2, wire1 = pool[i % len(pool)]
        state = rng.getstate()
        for name, wire, decode in (("v2", wire2, v2_accepts), ("v1", wire1, None)):
            rng.setstate(state)  # the same error draws for both framings
            bad = b"\x00" + corrupt(wire, rng)
            got = decode(bad) if decode else v1_accepts(bad, sizes)
            accepted[name] += len(got)
            escapes[name] += sum(1 for f in got if f != sent)
        if (i + 1) % 200000 == 0:
            print(f"  {i + 1} frames, {time.perf_counter() - t0:.0f} s", file=sys.stderr)
    dt = time.perf_counter() - t0
    print(f"escapes over {n} corrupted frames (Poisson(1) garbled bytes, 1 + Poisson(0.5) bit flips, "
          f"10 % with a burst <= 16 bits):")
    for name, label in (("v2", "CRC-32C + schema byte (protocol 2)"), ("v1", "CRC-16/XMODEM (protocol 1, baseline)")):
        rate = escapes[name] / n
        print(f"  {label:38s} escapes {escapes[name]:6d}  ({rate:.2e} per corrupted frame), "
              f"accepted {accepted[name]}, reached the CRC check {REACHED_CRC[name]}")
    if escapes["v2"]:
        print(f"  ratio v1 / v2 escapes: {escapes['v1'] / escapes['v2']:.1f}")
    else:
        print(f"  ratio: v2 has none; v1 has {escapes['v1']} (a 16-bit check lets about 1 in 65536 "
              f"well-framed corrupted frames through)")
    print(f"  {dt:.0f} s for both, {dt / n * 1e6:.1f} us a frame")


# --- 2. acknowledgements through a corrupting proxy --------------------------------------------

class CorruptingProxy:
    """A pty for the driver; every byte to and from the simulated AVR's pty has its bits flipped
    with probability ``ber``."""

    def __init__(self, target: str, ber: float, seed: int) -> None:
        self.rng = random.Random(seed)
        self.ber = ber
        self.master, slave = os.openpty()
        tty.setraw(slave)
        self.path = os.ttyname(slave)
        self._slave = slave
        self.target = os.open(target, os.O_RDWR | os.O_NOCTTY)
        tty.setraw(self.target)
        self.flipped = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _mangle(self, data: bytes) -> bytes:
        out = bytearray(data)
        for i in range(len(out)):
            for b in range(10):  # 8N1: the start and stop bits can be hit too (a framing error)
                if self.rng.random() < self.ber:
                    self.flipped += 1
                    out[i] ^= (1 << b) if b < 8 else 0xFF  # a hit start/stop bit garbles the byte
        return bytes(out)

    def _run(self) -> None:
        while not self._stop.is_set():
            ready, _, _ = select.select([self.master, self.target], [], [], 0.01)
            for fd in ready:
                try:
                    data = os.read(fd, 4096)
                except OSError:
                    continue
                other = self.target if fd == self.master else self.master
                try:
                    os.write(other, self._mangle(data))
                except OSError:
                    pass

    def close(self) -> None:
        self._stop.set()
        self._thread.join(2)
        for fd in (self.master, self._slave, self.target):
            os.close(fd)


def ack_run(seconds: float, ber: float, resend: bool) -> dict[str, float]:
    from aroa_bt.drivers.arduino import ArduinoRover
    from aroa_bt.drivers.rover import Command

    proc = subprocess.Popen([str(SIM), str(ELF)], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    port = ""
    for line in proc.stdout:
        if line.startswith("PTY "):
            port = line.split()[1]
            break
    threading.Thread(target=lambda: [None for _ in proc.stdout], daemon=True).start()
    proxy = CorruptingProxy(port, ber, seed=7)
    rover = ArduinoRover(proxy.path, 57600, resend_period=0.08 if resend else 3600.0)
    try:
        end = time.monotonic() + 8
        while time.monotonic() < end and not rover.health().ok:
            time.sleep(0.02)
        sent, ok_ticks, ticks = [], 0, 0
        t0 = time.monotonic()
        next_cmd = t0
        while time.monotonic() - t0 < seconds:
            now = time.monotonic()
            if now >= next_cmd:
                sent.append(rover.send(Command.STOP if len(sent) % 2 else Command.TURN_LEFT,
                                       rover.telemetry().pose.heading if rover.telemetry() else 0.0))
                next_cmd += 0.2
            h = rover.health()
            ticks += 1
            ok_ticks += h.ok
            time.sleep(0.033)
        time.sleep(0.5)
        answered = sum(1 for s in sent if rover.result(s) is not None)
        c = rover.health().counters
        return {"commands": len(sent), "answered": answered, "ok_share": ok_ticks / max(1, ticks),
                "resends": c["resends"], "acks_missing": c["acks_missing"], "stale": c["commands_stale"],
                "bits_flipped": proxy.flipped, "crc_errors": c["crc_errors"],
                "rover_rx_bad": c["rover_rx_bad"]}
    finally:
        rover.close()
        proxy.close()
        proc.kill()
        proc.wait()


def bench_acks(seconds: float, ber: float) -> None:
    if not SIM.exists() or not ELF.exists():
        print(f"acks: skipped ({SIM} or {ELF} missing: make -C firmware all simavr)")
        return
    print(f"commands through a proxy flipping bits at BER {ber:g} both ways, one every 0.2 s for {seconds:g} s:")
    for resend, label in ((True, "resends every 0.08 s (protocol 2)"), (False, "one write a command (baseline)")):
        r = ack_run(seconds, ber, resend)
        print(f"  {label:36s} acknowledged {r['answered']:4d} of {r['commands']:4d} "
              f"({100 * r['answered'] / max(1, r['commands']):.1f} %), resends {r['resends']:g}, "
              f"missing acks counted {r['acks_missing']:g}, stale {r['stale']:g}; "
              f"health ok {100 * r['ok_share']:.0f} % of the time; bits flipped {r['bits_flipped']}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--frames", type=int, default=10**6)
    ap.add_argument("--seconds", type=float, default=30.0)
    ap.add_argument("--ber", type=float, default=1e-3)
    ap.add_argument("--no-sim", action="store_true", help="only the escapes")
    args = ap.parse_args()
    bench_escapes(args.frames)
    if not args.no_sim:
        bench_acks(args.seconds, args.ber)


if __name__ == "__main__":
    main()
