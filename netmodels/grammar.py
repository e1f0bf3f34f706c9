"""The link spec grammar: text such as ``128kbps,50ms,1%-loss`` -> a validated ``LinkSpec``.

Grammar: comma-joined terms, in any order, each at most once (``outage=`` may repeat):

=============================================  =================================================
``128kbps`` ``1.5Mbps`` ``64KBps`` ``unlimited``  rate (``rate=`` also accepted); b = bit, B = byte
``50ms`` (``latency=50ms``, ``delay=50ms``)     one-way propagation delay
``10ms-jitter[:uniform|normal|pareto][:corr=25%]``  jitter (netem's default: uniform +-10 ms)
``1%-loss`` (``loss=0.01``)                     independent (Bernoulli) packet loss
``ge-loss:p=1%:r=30%[:bad-loss=1][:good-loss=0]``  Gilbert-Elliott loss (netem ``gemodel``;
                                                ``1-h`` / ``1-k`` are accepted aliases; r
                                                defaults to 1 - p as in netem)
``queue=64KB`` ``queue=100pkts`` ``queue=unlimited``  drop-tail transmit-queue limit
``mtu=1500`` ``overhead=42B``                   packet size limit; per-packet header bytes
``reliable[:retries=8][:rto-min=200ms][:rto-init=1s][:rto-max=60s]``  ARQ, in-order delivery
``trace=FILE``                                  Mahimahi capacity trace instead of a rate
``outage=10s..12s``                             the link is down in [10 s, 12 s)
``reorder``                                     let jitter reorder packets
``pathloss=wifi-80211g[:exponent=3.5]``         distance-dependent rate and loss
``contact=10s..40s``                            up only in its contact windows (repeatable)
``rendezvous=FILE[:node=NAME]``                 contact windows of NAME from a file of
                                                ``node,t_start_s,t_end_s`` rows
                                                (``LinkSpec.for_node`` picks the node)
a preset name (``lte``, ``wifi``, ...)           the preset's terms; other terms override them
=============================================  =================================================

Preset names are data (``netmodels.preset_table``): the grammar resolves a name through the
table it is given (the built-in presets by default) into that preset's own terms. Link-model
plugins (``plugin:NAME``) are not part of this grammar: ``netmodels.spec.parse_link`` hands them
to ``netmodels.plugins``.
"""

from __future__ import annotations

import re
from dataclasses import replace
from typing import Any

from netmodels import units
from netmodels.contact import ContactWindow, load_contact_file
from netmodels.errors import NetmodelsError, did_you_mean
from netmodels.linkspec import (
    ARQ_OPTIONS,
    ArqConfig,
    BernoulliLoss,
    GilbertElliottLoss,
    LinkSpec,
    Outage,
)
from netmodels.maths import JITTER_DISTS
from netmodels.pathloss import PARAMETERS as PATHLOSS_PARAMETERS
from netmodels.pathloss import pathloss_profile
from netmodels.preset_table import PresetTable, builtin_table

_GE_KEYS = {"p": "p", "r": "r", "bad-loss": "bad_loss", "good-loss": "good_loss",
            "1-h": "bad_loss", "1-k": "good_loss"}
_KEYED = ("rate", "latency", "delay", "jitter", "loss", "queue", "mtu", "overhead", "trace",
          "outage", "pathloss", "contact", "rendezvous")
_WORDS = ("unlimited", "reliable", "reorder", "ge-loss", "-jitter", "-loss") + _KEYED


def _options(term: str, head: str, allowed: dict[str, str] | tuple[str, ...],
             flags: tuple[str, ...] = ()) -> tuple[dict[str, str], list[str]]:
    """Split ``head:key=value:flag`` options after ``head``."""
    values: dict[str, str] = {}
    seen_flags: list[str] = []
    for part in term.split(":")[1:]:
        key, eq, value = part.partition("=")
        if not eq and key in flags:
            seen_flags.append(key)
            continue
        if not eq or key not in allowed:
            names = list(allowed) + list(flags)
            raise NetmodelsError(f"{term}: unknown {head} option '{part}'"
                                 f"{did_you_mean(key, names)}; allowed: "
                                 f"{', '.join(f'{k}=...' for k in allowed)}"
                                 f"{', ' if flags else ''}{', '.join(flags)}")
        if key in values:
            raise NetmodelsError(f"{term}: option '{key}' given twice")
        values[key] = value
    return values, seen_flags


def _parse_jitter(term: str, amount: str) -> dict[str, Any]:
    values, flags = _options(term, "jitter", {"corr": "corr"}, JITTER_DISTS)
    if len(flags) > 1:
        raise NetmodelsError(f"{term}: give one distribution, not {', '.join(flags)}")
    out: dict[str, Any] = {"jitter_s": units.parse_duration_s(amount, what="jitter"),
                           "jitter_dist": flags[0] if flags else "uniform"}
    if "corr" in values:
        corr = units.parse_probability(values["corr"], what="jitter correlation")
        if corr >= 1.0:
            raise NetmodelsError(f"{term}: corr={values['corr']} must be < 1")
        out["jitter_corr"] = corr
    return out


def _parse_ge(term: str) -> dict[str, Any]:
    values, _ = _options(term, "ge-loss", _GE_KEYS)
    if "p" not in values:
        raise NetmodelsError(f"{term}: ge-loss needs p=... (Good -> Bad transition probability)")
    kw: dict[str, float] = {}
    for key, text in values.items():
        attr = _GE_KEYS[key]
        if attr in kw:
            raise NetmodelsError(f"{term}: {attr.replace('_', '-')} given twice (via '{key}')")
        kw[attr] = units.parse_probability(text, what=f"ge-loss {key}")
    kw.setdefault("r", 1.0 - kw["p"])
    return {"loss": GilbertElliottLoss(**kw)}


def _parse_reliable(term: str) -> dict[str, Any]:
    values, _ = _options(term, "reliable", ARQ_OPTIONS)
    kw: dict[str, Any] = {}
    for key, text in values.items():
        if key == "retries":
            if not text.isdigit():
                raise NetmodelsError(f"{term}: retries={text} must be a whole number >= 0")
            kw["retries"] = int(text)
        else:
            kw[ARQ_OPTIONS[key]] = units.parse_duration_s(text, what=key)
    return {"reliable": ArqConfig(**kw)}


def _parse_queue(term: str, value: str) -> dict[str, Any]:
    if value == "unlimited":
        return {"queue_bytes": None, "queue_packets": None}
    number, unit = units.split_quantity(value)
    if unit in units.PACKET_UNITS:
        if number < 0 or number != int(number):
            raise NetmodelsError(f"{term}: a packet limit must be a whole number >= 0")
        return {"queue_packets": int(number), "queue_bytes": None}
    if not unit:
        raise NetmodelsError(f"{term}: give a unit: bytes (B, KB, MB, KiB) or packets (pkts)")
    return {"queue_bytes": units.parse_size_bytes(value, what="queue"), "queue_packets": None}


def _parse_interval(term: str, value: str, name: str, noun: str, example: str,
                    reversed_hint: str = "") -> tuple[float, float]:
    """``START..END`` of an ``outage=`` or ``contact=`` term, in seconds."""
    start, sep, end = value.partition("..")
    if not sep:
        raise NetmodelsError(f"{term}: write {noun} as {name}=START..END (e.g. {example})")
    a = units.parse_duration_s(start, what=f"{name} start")
    b = units.parse_duration_s(end, what=f"{name} end")
    if not b > a:
        raise NetmodelsError(f"{term}: the end must be after the start{reversed_hint}")
    return a, b


def _parse_outage(term: str, value: str) -> Outage:
    return Outage(*_parse_interval(term, value, "outage", "an outage", "outage=10s..12s"))


def _parse_contact(term: str, value: str) -> ContactWindow:
    return ContactWindow(*_parse_interval(term, value, "contact", "a window", "contact=10s..40s",
                                          " (reversed or empty window)"))


def _parse_rendezvous(term: str, value: str) -> dict[str, Any]:
    path, _, rest = value.partition(":node=")
    if not path:
        raise NetmodelsError(f"{term}: give a file of node,t_start_s,t_end_s rows")
    table = load_contact_file(path)  # validate now: fail at load time, not mid-run
    if not rest:
        return {"rendezvous_path": path}
    return {"rendezvous_path": path, "rendezvous_node": rest, "contacts": table.for_node(rest)}


def _parse_pathloss(term: str, value: str) -> dict[str, Any]:
    name = value.split(":")[0]
    values, _ = _options(f"pathloss={value}", "pathloss", PATHLOSS_PARAMETERS)
    overrides = {}
    for key, text in values.items():
        try:
            overrides[PATHLOSS_PARAMETERS[key]] = float(text)
        except ValueError:
            raise NetmodelsError(f"{term}: {key}={text} is not a number") from None
    return {"pathloss": pathloss_profile(name, **overrides)}


def _parse_keyed(term: str, key: str, value: str) -> dict[str, Any]:
    if key == "rate":
        return {"rate_bps": units.parse_rate_bps(value)}
    if key in ("latency", "delay"):
        return {"latency_s": units.parse_duration_s(value, what="latency")}
    if key == "jitter":
        amount = value.split(":")[0]
        return _parse_jitter(f"{amount}-jitter{value[len(amount):]}", amount)
    if key == "loss":
        return {"loss": BernoulliLoss(units.parse_probability(value, what="loss"))}
    if key == "queue":
        return _parse_queue(term, value)
    if key in ("mtu", "overhead"):
        size = units.parse_size_bytes(value, what=key)
        return {"mtu_bytes" if key == "mtu" else "overhead_bytes": size}
    if key == "trace":
        from netmodels.trace import load_mahimahi_trace

        load_mahimahi_trace(value)  # validate now: fail at load time, not mid-run
        return {"trace_path": value}
    if key == "pathloss":
        return _parse_pathloss(term, value)
    if key == "rendezvous":
        return _parse_rendezvous(term, value)
    raise AssertionError(key)


def _parse_term(term: str, presets: PresetTable) -> tuple[str, dict[str, Any]]:
    """``(group, fields)``: the group names what the term sets, to catch duplicates."""
    if term == "unlimited":
        return "rate", {"rate_bps": None}
    if term == "reorder":
        return "reorder", {"reorder": True}
    if term == "reliable" or term.startswith("reliable:"):
        return "reliable", _parse_reliable(term)
    if term == "ge-loss" or term.startswith("ge-loss:"):
        return "loss", _parse_ge(term)
    head = term.split(":")[0]
    if head.endswith("-jitter"):
        return "jitter", _parse_jitter(term, head[: -len("-jitter")])
    if term.endswith("-loss"):
        return "loss", {"loss": BernoulliLoss(units.parse_probability(term[:-5], what="loss"))}
    key, eq, value = term.partition("=")
    if eq:
        if key not in _KEYED:
            raise NetmodelsError(f"{term}: unknown link term '{key}='{did_you_mean(key, _KEYED)}; "
                                 f"allowed: {', '.join(k + '=' for k in _KEYED)}")
        group = {"delay": "latency"}.get(key, key)
        if key == "contact":
            return "contact", {"contact": _parse_contact(term, value)}
        return ("outage" if key == "outage" else group), (
            {"outage": _parse_outage(term, value)} if key == "outage"
            else _parse_keyed(term, key, value))
    if term in presets:
        return "preset", {"preset": term}
    if units.is_quantity(term):
        _, unit = units.split_quantity(term)
        if unit in units.RATE_UNITS_BPS:
            return "rate", {"rate_bps": units.parse_rate_bps(term)}
        if unit in units.TIME_UNITS_PER_S:
            return "latency", {"latency_s": units.parse_duration_s(term, what="latency")}
        raise units._unknown_unit(term, unit, {
            "rate": tuple(units.RATE_UNITS_BPS), "time": tuple(units.TIME_UNITS_PER_S)})
    m = re.match(r"^([-+.0-9]+[A-Za-z%]*)(-[A-Za-z]+)$", term)
    hint = (did_you_mean(m.group(2), ("-jitter", "-loss")).replace("'-", f"'{m.group(1)}-")
            if m else did_you_mean(term, list(_WORDS) + list(presets.names())))
    raise NetmodelsError(
        f"{term}: unknown link term{hint}; "
        f"expected a rate (128kbps), a latency (50ms), 10ms-jitter, 1%-loss, ge-loss:p=..., "
        f"queue=, mtu=, overhead=, reliable, trace=, outage=, reorder, pathloss=, contact=, "
        f"rendezvous=, or a preset "
        f"({', '.join(presets.names())})")


def preset_spec(name: str, presets: PresetTable | None = None) -> LinkSpec:
    """The ``LinkSpec`` of a preset (its text parsed with the same table, so that presets may
    build on one another)."""
    presets = builtin_table() if presets is None else presets
    return parse_link(presets.info(name).spec_text, presets)


def parse_link(text: str, presets: PresetTable | None = None) -> LinkSpec:
    """Parse a link spec string (see the module docstring) into a validated ``LinkSpec``;
    preset names are looked up in ``presets`` (default: the built-in ones)."""
    if presets is None:
        presets = builtin_table()
    if isinstance(text, str) and text.strip().startswith("plugin:"):
        raise NetmodelsError(f"{text.strip()}: a link-model plugin, not a link spec of this "
                             f"grammar; parse it with netmodels.parse_link and build the link "
                             f"with netmodels.plugins.make_link")
    if not isinstance(text, str) or not text.strip():
        raise NetmodelsError(f"link spec {text!r}: empty; give e.g. 128kbps,50ms or a preset "
                             f"({', '.join(presets.names())})")
    seen: dict[str, str] = {}
    base: LinkSpec | None = None
    changes: dict[str, Any] = {}
    outages: list[Outage] = []
    contacts: list[ContactWindow] = []
    for raw in text.split(","):
        term = raw.strip()
        if not term:
            raise NetmodelsError(f"link spec {text!r}: empty term (two commas in a row?)")
        try:
            group, values = _parse_term(term, presets)
        except NetmodelsError as exc:
            if str(exc).startswith(term):
                raise
            raise NetmodelsError(f"{term}: {exc}") from None
        if group in seen and group not in ("outage", "contact"):
            raise NetmodelsError(f"link spec {text!r}: '{term}' sets the {group} again "
                                 f"(already set by '{seen[group]}')")
        seen[group] = term
        if group == "preset":
            base = preset_spec(values["preset"], presets)
        elif group == "outage":
            outages.append(values["outage"])
        elif group == "contact":
            contacts.append(values["contact"])
        else:
            changes.update(values)
    spec = base or LinkSpec()
    if outages:
        changes["outages"] = tuple(outages)
    if contacts:
        if "rendezvous" in seen:
            raise NetmodelsError(f"link spec {text!r}: give contact= windows or a rendezvous= "
                                 f"file, not both")
        changes["contacts"] = tuple(contacts)
    if "rate" in seen or "trace" in seen or "pathloss" in seen:  # a new capacity replaces the old
        changes = {"rate_bps": None, "trace_path": None, "pathloss": None, **changes}
    try:
        return replace(spec, **changes)
    except NetmodelsError as exc:
        raise NetmodelsError(f"link spec {text!r}: {exc}") from None
