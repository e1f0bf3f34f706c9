"""toy-radio: a fixed-rate FIFO radio with a constant latency and independent message loss.

``plugin:toy-radio:rate_kbps=256;latency_ms=20;loss=0.02`` (every option optional). A message
of S bytes is sent as UDP/IPv4 packets of at most 1472 payload bytes, each with 42 bytes of
headers; it waits for the radio to be free, takes its wire bytes x 8 / rate to send, and
arrives ``latency`` later unless it is lost (probability ``loss`` per message).
"""

from __future__ import annotations

import math

from netmodels.plugins import LinkPlugin, Transmission

PAYLOAD_BYTES = 1472
HEADER_BYTES = 42
DEFAULTS = {"rate_kbps": 256.0, "latency_ms": 20.0, "loss": 0.02}


def parse_options(args: str) -> dict[str, float]:
    options = dict(DEFAULTS)
    for item in filter(None, args.split(";")):
        key, _, value = item.partition("=")
        if key not in DEFAULTS:
            raise ValueError(f"unknown option {key!r}; allowed: {', '.join(DEFAULTS)}")
        try:
            options[key] = float(value)
        except ValueError:
            raise ValueError(f"{key}={value!r} is not a number") from None
    if options["rate_kbps"] <= 0 or options["latency_ms"] < 0 or not 0 <= options["loss"] <= 1:
        raise ValueError(f"need rate_kbps > 0, latency_ms >= 0, 0 <= loss <= 1; got {options}")
    return options


class ToyRadio:
    def __init__(self, args: str, rng) -> None:
        o = parse_options(args)
        self.rate_bps = o["rate_kbps"] * 1e3
        self.latency_s = o["latency_ms"] * 1e-3
        self.loss = o["loss"]
        self.rng = rng
        self.busy_until_s = 0.0

    def transmit(self, t_send_s: float, size_bytes: int) -> Transmission:
        packets = max(1, math.ceil(size_bytes / PAYLOAD_BYTES))
        wire = size_bytes + packets * HEADER_BYTES
        start = max(t_send_s, self.busy_until_s)
        self.busy_until_s = start + wire * 8 / self.rate_bps
        lost = self.rng.random() < self.loss
        return Transmission(self.busy_until_s, None if lost else self.busy_until_s + self.latency_s,
                            wire)


PLUGIN = LinkPlugin(ToyRadio, summary="fixed-rate FIFO radio, constant latency, message loss",
                    examples=("", "rate_kbps=64;latency_ms=0;loss=0", "rate_kbps=2000;loss=0.3"))
