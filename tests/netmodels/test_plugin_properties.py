"""The link invariants of test_properties.py, checked on link-model plugins (hypothesis):
the example package's toy radio (imported from examples/, no install needed) and every link
plugin installed (entry point group ``mrsim.links``), each with its own example arguments.

Bytes conserved (at the end and at any instant), FIFO within a flow, never faster than the
model's declared rate, same seed same result; and a model that breaks FIFO stops the run with
one line naming it."""

from __future__ import annotations

import importlib
import math
import sys
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from netmodels.errors import NetmodelsError
from netmodels.plugins import LinkPlugin, PluginLinkSpec, Transmission, find_plugins, load_plugin, replay_plugin
from tests.mrsim.plugins_support import Overtaking
from tests.netmodels.helpers import send_traces
from tests.netmodels.test_properties import SETTINGS

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "plugin_example"


def _example_plugin() -> LinkPlugin:
    sys.path.insert(0, str(EXAMPLE))
    try:
        return importlib.import_module("mrsim_plugin_example.link").PLUGIN
    finally:
        sys.path.remove(str(EXAMPLE))


def _plugins() -> list:
    out = [pytest.param(("toy-radio", "examples/plugin_example", _example_plugin()), id="example-toy-radio")]
    found, _ = find_plugins()
    for name, (package, load) in sorted(found.items()):
        out.append(pytest.param((name, package, load_plugin(name, package, load)),
                                id=f"installed-{name}"))
    return out


def _specs(entry) -> list[PluginLinkSpec]:
    from netmodels.plugins import parse_plugin_link

    name, package, plugin = entry
    return [parse_plugin_link(f"plugin:{name}" + (f":{a}" if a else ""), [(name, package, plugin)])
            for a in plugin.examples]


def _replay(spec, sends, seed, t_stop=None):
    return replay_plugin(spec, sends, seed, until=t_stop)


@pytest.fixture(scope="module", params=_plugins())
def plugin_specs(request):
    return _specs(request.param)


@SETTINGS
@given(data=st.data(), sends=send_traces(), seed=st.integers(0, 2**32 - 1))
def test_bytes_are_conserved(plugin_specs, data, sends, seed):
    spec = data.draw(st.sampled_from(plugin_specs))
    link, deliveries = _replay(spec, sends, seed)
    s = link.stats
    assert s.messages_offered == len(sends) == s.messages_delivered + s.messages_lost
    assert s.wire_bytes_in_flight == 0 and s.messages_in_flight == 0 and link.queue_bytes == 0
    assert (s.wire_bytes_offered + s.wire_bytes_retransmitted
            == s.wire_bytes_received + s.wire_bytes_lost + s.wire_bytes_dropped)
    assert s.bytes_delivered == sum(d.size_bytes for d in deliveries if d.delivered)
    assert all(d.wire_bytes >= d.size_bytes for d in deliveries)


@SETTINGS
@given(data=st.data(), sends=send_traces(), seed=st.integers(0, 2**32 - 1),
       t_stop=st.floats(0.001, 6.0))
def test_bytes_are_conserved_at_any_instant(plugin_specs, data, sends, seed, t_stop):
    spec = data.draw(st.sampled_from(plugin_specs))
    link, _ = _replay(spec, sends, seed, t_stop)
    s = link.stats
    assert s.messages_offered == s.messages_delivered + s.messages_lost + s.messages_in_flight
    assert (s.wire_bytes_offered + s.wire_bytes_retransmitted
            == s.wire_bytes_received + s.wire_bytes_lost + s.wire_bytes_dropped
            + s.wire_bytes_in_flight)
    assert 0 <= s.queue_bytes <= s.wire_bytes_in_flight


@SETTINGS
@given(data=st.data(), sends=send_traces(), seed=st.integers(0, 2**32 - 1))
def test_fifo_within_a_flow_and_causal(plugin_specs, data, sends, seed):
    spec = data.draw(st.sampled_from(plugin_specs))
    _, deliveries = _replay(spec, sends, seed)
    arrived = [d.t_delivered_s for d in deliveries if d.delivered]
    assert arrived == sorted(arrived)
    for d in deliveries:
        assert d.t_left_queue_s >= d.t_sent_s - 1e-9
        assert not d.delivered or d.t_delivered_s >= d.t_left_queue_s - 1e-9


@SETTINGS
@given(data=st.data(), sends=send_traces(max_size=40_000, max_n=60), seed=st.integers(0, 2**32 - 1))
def test_never_faster_than_its_rate(plugin_specs, data, sends, seed):
    spec = data.draw(st.sampled_from(plugin_specs))
    if spec.rate_bps is None:
        return
    _, deliveries = _replay(spec, sends, seed)
    got = [(d.t_delivered_s, d.wire_bytes) for d in deliveries if d.delivered]
    for i in range(len(got)):
        total = 0
        for j in range(i, len(got)):
            total += got[j][1]
            assert total <= spec.rate_bps * (got[j][0] - got[i][0]) / 8 + got[i][1] + 1e-6


@SETTINGS
@given(data=st.data(), sends=send_traces(), seed=st.integers(0, 2**32 - 1))
def test_same_seed_same_result(plugin_specs, data, sends, seed):
    spec = data.draw(st.sampled_from(plugin_specs))
    a = [(d.t_delivered_s, d.t_left_queue_s) for d in _replay(spec, sends, seed)[1]]
    b = [(d.t_delivered_s, d.t_left_queue_s) for d in _replay(spec, sends, seed)[1]]
    assert a == b


def _one_spec(factory, name="bad"):
    from netmodels.plugins import parse_plugin_link

    return parse_plugin_link(f"plugin:{name}", [(name, "badpkg 0.1", LinkPlugin(factory))])


def test_a_model_that_breaks_fifo_stops_the_run_with_one_line():
    with pytest.raises(NetmodelsError) as err:
        _replay(_one_spec(Overtaking), [(0.0, 100), (0.01, 100)], 0)
    msg = str(err.value)
    assert msg.startswith("link plugin 'bad' (badpkg 0.1): a message arrived at 0.011000 s, "
                          "before one sent earlier (0.500000 s)") and "\n" not in msg


def test_a_model_that_raises_or_returns_nonsense_is_one_line():
    class Raises:
        rate_bps = None

        def __init__(self, args, rng):
            pass

        def transmit(self, t, n):
            raise ZeroDivisionError("division by zero")

    with pytest.raises(NetmodelsError, match=r"^link plugin 'bad' \(badpkg 0.1\): transmit raised "
                                             r"ZeroDivisionError: division by zero$"):
        _replay(_one_spec(Raises), [(0.0, 10)], 0)

    class Early(Raises):
        def transmit(self, t, n):
            return Transmission(t - 1.0, t, n)

    with pytest.raises(NetmodelsError, match="left the queue at .* before it was sent"):
        _replay(_one_spec(Early), [(2.0, 10)], 0)


def test_bad_arguments_and_unknown_plugins_are_one_line():
    from netmodels import parse_link

    plugin = _example_plugin()
    with pytest.raises(NetmodelsError) as err:
        from netmodels.plugins import parse_plugin_link

        parse_plugin_link("plugin:toy-radio:rate=5", [("toy-radio", "examplepkg 0.1", plugin)])
    assert str(err.value) == ("link plugin 'toy-radio' (examplepkg 0.1): ValueError: unknown "
                              "option 'rate'; allowed: rate_kbps, latency_ms, loss")
    with pytest.raises(NetmodelsError, match="unknown link plugin 'nosuch'"):
        parse_link("plugin:nosuch")


def test_ideal_model_timings_are_exact():
    """The toy radio's arithmetic, by hand: 1000 B + 42 B header at 64 kbit/s, 0 latency."""
    spec = _specs(("toy-radio", "examples", _example_plugin()))[1]  # rate_kbps=64;latency_ms=0;loss=0
    _, (a, b) = _replay(spec, [(0.0, 1000), (0.0, 1000)], 0)
    assert math.isclose(a.t_delivered_s, 1042 * 8 / 64e3)
    assert math.isclose(b.t_delivered_s, 2 * 1042 * 8 / 64e3)
    assert spec.to_dict()["rate_bps"] == 64e3
