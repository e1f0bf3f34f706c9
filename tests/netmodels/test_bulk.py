"""The bulk replay (numpy) against the packet-by-packet engine: identical results, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from netmodels import BernoulliLoss, LinkSpec, NetmodelsError, parse_link, simulate_trace
from netmodels.engine import Engine
from netmodels.fifo import departures_loop_s, fifo_departures_s
from netmodels.loss import BernoulliLossProcess, GilbertElliottLossProcess
from tests.netmodels.helpers import link_specs, send_traces
from tests.netmodels.test_properties import SETTINGS

SEEDS = st.integers(0, 2**32 - 1)


def _same(a: list, b: list) -> bool:
    """Equal element by element, floats bit for bit (``==`` on lists would too, but say so)."""
    return len(a) == len(b) and all(
        (x is None and y is None) or (x is not None and y is not None and
                                      np.float64(x).tobytes() == np.float64(y).tobytes())
        for x, y in zip(a, b))


@SETTINGS
@given(link_specs(reliable=False, outages=False), send_traces(max_n=120), SEEDS)
def test_bulk_and_engine_agree_exactly(spec, sends, seed):
    """Delivery times to the bit and the same losses; where the queue overflows, ``auto`` falls
    back to the engine (so it still agrees) and ``bulk`` refuses."""
    engine = simulate_trace(spec, sends, seed, method="engine")
    assert _same(simulate_trace(spec, sends, seed), engine)
    try:
        bulk = simulate_trace(spec, sends, seed, method="bulk")
    except NetmodelsError as exc:
        assert "does not apply" in str(exc)
        assert sends and (spec.queue_bytes is not None or spec.queue_packets is not None)
    else:
        assert _same(bulk, engine)


@SETTINGS
@given(link_specs(), send_traces(), SEEDS)
def test_auto_agrees_with_the_engine_on_every_spec(spec, sends, seed):
    assert _same(simulate_trace(spec, sends, seed), simulate_trace(spec, sends, seed,
                                                                   method="engine"))


@SETTINGS
@given(st.lists(st.tuples(st.sampled_from([0.0, 1e-3, 8.336e-3, 0.01]),
                          st.sampled_from([40, 1042, 1514])), min_size=1, max_size=300),
       st.sampled_from([1e6, 1.2e6, 128e3]))
def test_departures_match_the_recurrence_at_near_ties(steps, rate):
    """Sends spaced by exactly one service time (ties that prefix sums round either way)."""
    gaps, wire = zip(*steps)
    a = np.cumsum(gaps)
    s = np.array(wire) * 8.0 / rate
    got, want = fifo_departures_s(a, s), departures_loop_s(a, s)
    assert got[0].tobytes() == want[0].tobytes() and got[1].tobytes() == want[1].tobytes()


def test_departures_long_busy_periods_and_back_to_back_packets():
    rng = np.random.default_rng(5)
    a = np.cumsum(rng.exponential(1e-3, 5000))
    a[rng.random(5000) < 0.5] = -np.inf  # later packets of a message: back to back
    a[0] = 0.0
    s = rng.exponential(1.1e-3, 5000)
    for busy in (0.0, 2.0):
        got, want = fifo_departures_s(a, s, busy), departures_loop_s(a, s, busy)
        assert got[1].tobytes() == want[1].tobytes() and got[0].tobytes() == want[0].tobytes()


def test_a_large_queue_that_never_fills_is_replayed_in_bulk():
    sends = [(i * 0.01, 100 + 3000 * (i % 3)) for i in range(2000)]
    text = "10Mbps,50ms,10ms-jitter,1%-loss,queue=1000pkts"
    bulk = simulate_trace(text, sends, 4, method="bulk")
    assert _same(bulk, simulate_trace(text, sends, 4, method="engine"))
    assert 0 < sum(t is None for t in bulk) < 100


def test_an_overflowing_queue_falls_back_to_the_engine():
    sends = [(0.0, 1000)] * 5
    with pytest.raises(NetmodelsError, match="does not apply"):
        simulate_trace("1Mbps,queue=2pkts", sends, method="bulk")
    assert [t is not None for t in simulate_trace("1Mbps,queue=2pkts", sends)] == [
        True, True, True, False, False]


def test_bulk_refuses_what_it_does_not_model():
    for text in ("1Mbps,reliable", "1Mbps,outage=1s..2s", "1Mbps,contact=0s..5s"):
        with pytest.raises(NetmodelsError, match="does not apply"):
            simulate_trace(text, [(0.0, 100)], method="bulk")
    spec = parse_link("pathloss=wifi-80211g")
    with pytest.raises(NetmodelsError, match="does not apply"):
        simulate_trace(spec, [(0.0, 100)], method="bulk", distance_m=lambda t: 10.0)
    with pytest.raises(NetmodelsError, match="method='fast'"):
        simulate_trace("1Mbps", [(0.0, 100)], method="fast")


def test_fixed_distance_pathloss_is_replayed_in_bulk():
    sends = [(i * 0.002, 1200) for i in range(3000)]
    spec = parse_link("pathloss=wifi-80211g")
    for d in (5.0, 80.0):
        assert _same(simulate_trace(spec, sends, 2, distance_m=d, method="bulk"),
                     simulate_trace(spec, sends, 2, distance_m=d, method="engine"))


def test_array_input_equals_list_input():
    sends = [(0.5 * i, 10 * i) for i in range(50)]
    assert simulate_trace("1Mbps,1%-loss", np.array(sends), 3) == simulate_trace(
        "1Mbps,1%-loss", sends, 3)
    assert simulate_trace("1Mbps", np.zeros((0, 2))) == []


@given(st.lists(st.integers(1, 50), min_size=1, max_size=20), SEEDS,
       st.sampled_from(["bernoulli", "ge"]))
def test_loss_draws_do_not_depend_on_how_they_are_grouped(chunks, seed, kind):
    """What makes bulk draws equal the engine's message-by-message draws."""
    def make():
        rng = np.random.default_rng(seed)
        if kind == "bernoulli":
            return BernoulliLossProcess(0.2, rng)
        return GilbertElliottLossProcess(0.1, 0.3, 0.8, 0.02, rng)

    whole = make().losses_in(sum(chunks))
    p, pieces, base = make(), [], 0
    for n in chunks:
        pieces.extend(base + i for i in p.losses_in(n))
        base += n
    assert pieces == whole


def test_jitter_offsets_in_one_block_equal_one_by_one():
    spec = LinkSpec(rate_bps=1e6, jitter_s=0.01, jitter_dist="pareto", loss=BernoulliLoss(0.0))
    a = Engine(spec, np.random.default_rng(9))
    b = Engine(spec, np.random.default_rng(9))
    a.add_port(), b.add_port()
    bulk = a.bulk_fates(0, 1300)[1]
    one_by_one = [b.bulk_fates(0, 1)[1][0] for _ in range(1300)]
    assert bulk.tolist() == one_by_one


def test_an_overflow_late_in_a_long_trace_is_found():
    """Past the probe of the first messages: the full check still sends it to the engine."""
    sends = [(i * 0.01, 100) for i in range(1000)] + [(10.0, 1000)] * 5
    assert simulate_trace("1Mbps,queue=2pkts", sends)[-5:][3:] == [None, None]
    with pytest.raises(NetmodelsError, match="does not apply"):
        simulate_trace("1Mbps,queue=2pkts", sends, method="bulk")


def test_a_plugin_spec_is_refused_in_one_line():
    class Plugin:
        def label(self):
            return "plugin:toy"

    with pytest.raises(NetmodelsError, match="plugin:toy: simulate_trace replays a netmodels"):
        simulate_trace(Plugin(), [(0.0, 10)])
    with pytest.raises(NetmodelsError, match="link-model plugin"):
        simulate_trace("plugin:toy", [(0.0, 10)])
