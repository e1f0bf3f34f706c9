"""Speed of the link models (prints figures; not a test).

1. ``simulate_trace`` packets per second on one core (CPU time), before and after the bulk
   replay: ``engine`` is the packet-by-packet replay (what every spec used before the bulk path;
   ``method="engine"``), ``auto`` what ``simulate_trace`` does by default (bulk with numpy where
   the link is a plain FIFO datagram link whose queue never overflows, else the engine). Target:
   >= 1,000,000 packets/s for single-packet messages on an unlimited or large queue, and the
   general path (reliable, an overflowing queue, ...) no slower than the engine. Both methods
   give identical results (tests/netmodels/test_bulk.py); the bench checks that too.
2. A SimPy world of 10 robots sending ~30 kB keyframe messages at 7 Hz: run time (CPU, which a
   busy shared machine disturbs less than wall time) with real links compared with unlimited
   links. Target: links add < 20 %. Measured twice: with bare robot processes (the link is then
   almost all the work there is) and with robots that build each message's bytes, as mrsim's
   robots do (encoding a keyframe).

    python benchmarks/bench_netmodels.py [--quick] [--trace-only]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import simpy

from netmodels import Link, SharedMedium, parse_link, simulate_trace

TRACE_SPECS = [
    "unlimited",
    "10Mbps,50ms",
    "10Mbps,50ms,1%-loss,queue=64KB",
    "10Mbps,50ms,10ms-jitter,1%-loss,queue=1000pkts",
    "10Mbps,50ms,ge-loss:p=1%:r=30%",
    "lte",
    "10Mbps,50ms,1%-loss,reliable",
]
SIZE_SPECS = ["unlimited", "10Mbps,50ms,1%-loss", "10Mbps,50ms,10ms-jitter,1%-loss,queue=1000pkts"]
ENGINE_MAX_PACKETS = 400_000  # the engine's rate does not depend on the trace length beyond this

WORLD_LINKS = [
    "2Mbps,20ms,5ms-jitter,1%-loss,queue=64KB",
    "lte",
    "wifi-edge",
    "2Mbps,20ms,1%-loss,reliable",
]


def _best(fn, repeat: int) -> tuple[float, float]:
    """Best (cpu_s, wall_s) of ``repeat`` runs."""
    best_cpu = best_wall = float("inf")
    for _ in range(repeat):
        c0, w0 = time.process_time(), time.perf_counter()
        fn()
        best_cpu = min(best_cpu, time.process_time() - c0)
        best_wall = min(best_wall, time.perf_counter() - w0)
    return best_cpu, best_wall


def _sends(spec_text: str, size: int, n: int, load: float = 0.7) -> list[tuple[float, int]]:
    """``n`` messages of ``size`` bytes, Poisson arrivals at ``load`` of the link's rate."""
    spec = parse_link(spec_text)
    per_msg = max(1, -(-size // spec.payload_per_packet_bytes))
    rate = spec.rate_bps or 1e7
    gaps = np.random.default_rng(0).exponential((size + 42 * per_msg) * 8 / rate / load, n)
    return list(zip(np.cumsum(gaps).tolist(), [size] * n))


def _rates(text: str, sends, repeat: int) -> tuple[float, float | None, str]:
    """``(auto packets/s, engine packets/s or None, path auto took)``; checks both agree."""
    spec = parse_link(text)
    per_msg = max(1, -(-sends[0][1] // spec.payload_per_packet_bytes))
    n_pkts = len(sends) * per_msg
    auto_cpu, _ = _best(lambda: simulate_trace(spec, sends), repeat)
    try:
        simulate_trace(spec, sends[:1000], method="bulk")
        simulate_trace(spec, sends, method="bulk")
        path = "bulk"
    except Exception:  # noqa: BLE001 - the bulk path does not apply: auto used the engine
        path = "engine"
    engine = None
    if n_pkts <= ENGINE_MAX_PACKETS:
        engine_cpu, _ = _best(lambda: simulate_trace(spec, sends, method="engine"), repeat)
        engine = n_pkts / engine_cpu
        if simulate_trace(spec, sends, 7) != simulate_trace(spec, sends, 7, method="engine"):
            raise SystemExit(f"{text}: auto and engine disagree")
    return n_pkts / auto_cpu, engine, path


def _row(text: str, size: int, n: int, repeat: int) -> None:
    auto, engine, path = _rates(text, _sends(text, size, n), repeat)
    per_msg = max(1, -(-size // parse_link(text).payload_per_packet_bytes))
    eng = f"{engine:12,.0f}" if engine else f"{'(skipped)':>12s}"
    speedup = f"{auto / engine:7.1f}x" if engine else f"{'':8s}"
    print(f"  {text:48s} {size:6d} {n * per_msg:9,d} {eng} {auto:12,.0f} {speedup} {path}")


def bench_trace(n_packets: int, sizes_n: tuple[int, ...], repeat: int) -> None:
    head = (f"  {'spec':48s} {'bytes':>6s} {'packets':>9s} {'engine p/s':>12s} "
            f"{'auto p/s':>12s} {'speed-up':>8s} path")
    print(f"simulate_trace: packets per second, CPU time of one core, best of {repeat}; "
          f"Poisson sends at load 0.7; engine = packet by packet (before), auto = default (after)")
    print("\nsingle-packet (100 B) messages, several trace lengths")
    print(head)
    for text in SIZE_SPECS:
        for n in sizes_n:
            _row(text, 100, n, repeat)
    print(f"\nevery spec, {n_packets:,d} packets per trace")
    print(head)
    for size in (100, 30_000):
        for text in TRACE_SPECS:
            per_msg = max(1, -(-size // parse_link(text).payload_per_packet_bytes))
            _row(text, size, max(1, n_packets // per_msg), repeat)


def _world(link_text: str | None, duration_s: float, encode: bool, shared: bool = False) -> int:
    env = simpy.Environment()
    seeds = np.random.SeedSequence(1).spawn(11)
    if link_text is None:
        links = [Link(env, "unlimited", None, f"r{i}") for i in range(10)]
    elif shared:
        cell = SharedMedium(env, link_text, np.random.default_rng(seeds[10]),
                            scheduling="round-robin")
        links = [cell.link(f"r{i}") for i in range(10)]
    else:
        links = [Link(env, link_text, np.random.default_rng(s), f"r{i}")
                 for i, s in zip(range(10), seeds)]
    delivered = [0]
    data_rng = np.random.default_rng(2)
    features = data_rng.integers(0, 255, 30_000, dtype=np.uint8)

    def on_delivery(ev):
        if ev.value.delivered:
            delivered[0] += 1

    def robot(env, link, phase_s):
        yield env.timeout(phase_s)
        i = 0
        while True:
            payload = (features ^ np.uint8(i & 0xFF)).tobytes() if encode else None
            size = len(payload) if encode else 30_000
            link.send(i, size, payload).callbacks.append(on_delivery)
            i += 1
            yield env.timeout(1 / 7)

    for k, link in enumerate(links):
        env.process(robot(env, link, k * 0.013))
    env.run(until=duration_s)
    return delivered[0]


def bench_world(duration_s: float, repeat: int) -> None:
    n_msgs = int(10 * 7 * duration_s)
    print(f"\n10-robot SimPy world, 30 kB messages at 7 Hz, {duration_s:g} s simulated "
          f"({n_msgs} messages), best of {repeat} (CPU time)")
    for encode in (False, True):
        label = "robots encode each message" if encode else "bare robot processes"
        base, _ = _best(lambda e=encode: _world(None, duration_s, e), repeat)
        print(f"  {label}: unlimited links {base * 1e3:8.1f} ms")
        for text, shared in [(t, False) for t in WORLD_LINKS] + [("wifi-good", True)]:
            cpu, _ = _best(lambda t=text, s=shared, e=encode: _world(t, duration_s, e, s), repeat)
            name = f"{text} (shared medium, round robin)" if shared else text
            extra_us = (cpu - base) / n_msgs * 1e6
            print(f"    {name:46s} {cpu * 1e3:8.1f} ms  overhead {100 * (cpu / base - 1):+6.1f} %"
                  f"  ({extra_us:5.1f} us/message; < 20 % once the world spends "
                  f">= {5 * extra_us:4.0f} us per message elsewhere)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="smaller runs")
    ap.add_argument("--trace-only", action="store_true", help="only simulate_trace")
    args = ap.parse_args()
    if args.quick:
        bench_trace(100_000, (10_000, 100_000), 2)
    else:
        bench_trace(400_000, (10_000, 100_000, 1_000_000), 3)
    if not args.trace_only:
        bench_world(60.0 if args.quick else 300.0, 2 if args.quick else 3)


if __name__ == "__main__":
    main()
