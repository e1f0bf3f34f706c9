"""netmodels: emulated communication links, faithful to netem, tbf and Mahimahi.

Depends on numpy and simpy only (networkx for ``Topology``), never on mrsim.

Semantics
---------
* **Packets.** A message of S bytes is split into packets of at most ``mtu - 28`` payload bytes
  (IPv4 + UDP headers); an empty message is one empty packet. Each packet occupies its payload
  plus ``overhead_bytes`` on the wire (default 42: Ethernet 14 + IPv4 20 + UDP 8). Serialisation
  time is wire bytes x 8 / rate.
* **Queue.** One FIFO transmit queue per link. The transmitter takes the head packet as soon as it
  is free; a packet that cannot be taken at once waits, and is dropped on arrival (drop-tail, per
  packet) when the waiting bytes or packets would exceed ``queue=`` (as bfifo/pfifo or a tbf
  limit). The default queue is unbounded (as Mahimahi's default droptail).
* **Delay.** Each packet arrives ``latency + jitter`` after its last bit left (never earlier than
  that bit left). Jitter is ``uniform`` on [-j, +j] by default (netem's default), or ``normal``
  (standard deviation j) or ``pareto`` (shape 3, mean 0, standard deviation j); ``corr=`` makes
  successive draws an AR(1) through a Gaussian copula (marginal kept). Packets are not reordered
  (a packet never arrives before one sent earlier) unless ``reorder`` is given.
* **Loss.** Per packet, on the channel: Bernoulli (``1%-loss``), or Gilbert-Elliott with netem's
  ``gemodel`` parameters p, r, 1-h (``bad-loss``), 1-k (``good-loss``); the chain starts Good.
* **Messages.** A message is delivered when its last packet arrives. Datagram mode (default): a
  message with a dropped or lost packet is lost; its event fires when its last packet would have
  arrived. Reliable mode (``reliable``): selective-repeat ARQ. Each transmission arms a timer of
  RTO (RFC 6298: SRTT/RTTVAR from RTT samples of packets sent once, Karn; initial 1 s, min 200 ms,
  max 60 s), doubled per retransmission; the ack returns after ``latency``. When the timer fires
  before the ack is back, the packet is queued again (at the tail) - spurious retransmissions
  included - up to ``retries`` times; retransmitted bytes are counted. Messages are released in
  order (head-of-line blocking as in a TCP stream); a message whose packet exhausts its retries,
  or which the queue dropped, is lost and no longer blocks the stream.
* **Capacity over time.** ``trace=FILE`` replaces the rate by a Mahimahi trace (one line per
  1500-byte delivery opportunity, millisecond timestamps, repeating with the last timestamp as its
  period; a packet leaves at the opportunity carrying its last byte). ``outage=A..B`` takes the
  link down in [A, B): transmission pauses (a packet in progress resumes afterwards) and packets
  wait in the queue; packets already propagating still arrive.
* **Shared medium.** ``SharedMedium`` is one transmitter for several senders: ``fifo`` (one shared
  queue) or ``round-robin`` (one queue per sender, one packet each in turn).
* **Distance.** ``pathloss=PROFILE`` gives rate and loss from a log-distance path-loss model and
  a rate table, at the distance the caller sets (``Link.set_distance_m`` or ``distance_fn``);
  a change applies to packets the transmitter takes from then on.
* **Topology.** ``Topology`` routes messages hop by hop along shortest paths of a networkx graph
  (each direction of an edge its own link); the star is ``Topology.star``; a robot cut off from
  the server is an error at construction.
* **Randomness.** Every link draws from the ``numpy.random.Generator`` it is given (spawned into
  independent streams for jitter and for each sender's loss); same spec and seed, same result.
  ``simulate_trace(spec, sends, seed)`` equals a ``Link`` given ``numpy.random.default_rng(seed)``.

Spec strings: see ``netmodels.grammar`` (the model: ``netmodels.linkspec``; both through
``netmodels.spec``); presets: ``netmodels.presets`` (their data: ``netmodels.preset_table``).
"""

from netmodels.errors import NetmodelsError
from netmodels.pathloss import PathLossModel, pathloss_profile
from netmodels.presets import Preset, PresetRegistry, default_presets, presets
from netmodels.replay import simulate_trace
from netmodels.simlink import Delivery, Link, LinkStats, SharedMedium
from netmodels.spec import (
    ArqConfig,
    BernoulliLoss,
    GilbertElliottLoss,
    LinkSpec,
    Outage,
    parse_link,
)
from netmodels.topology import Route, Topology

__all__ = [
    "ArqConfig", "BernoulliLoss", "Delivery", "GilbertElliottLoss", "Link", "LinkSpec",
    "LinkStats", "NetmodelsError", "Outage", "PathLossModel", "Preset", "PresetRegistry", "Route",
    "SharedMedium", "Topology", "default_presets", "parse_link", "pathloss_profile", "presets",
    "simulate_trace",
]
