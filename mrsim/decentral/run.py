"""A decentralised run end to end: simulate, evaluate (``mrsim.evaluate`` plus the mesh's own
figures), and the files only a mesh has (written before ``summary.json``):

- ``beliefs.csv``: per robot per second, what it knows (``mrsim.decentral.metrics``);
- ``loop_knowledge.csv``: per verified loop, who verified it, how many robots learnt it, how
  long until every robot knew it;
- ``mesh_contacts.csv``: who could talk to whom, when (``a,b,t_start_s,t_end_s``);
- ``components.csv``: the connected components over time and who optimised each;
- ``relayed.csv``: per relay node and second, the bytes routed through it;
- ``mesh_messages.csv``: per routed message, sender, receiver and the path it took
  (``src,dst,kind,id,size_bytes,t_sent_s,t_delivered_s,path``; empty delivery time: lost), the
  animation's input.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path


def simulate_and_evaluate(sc, prepared, robot_rngs, server_rngs, wall0: float):
    from mrsim.decentral.metrics import belief_rows, decentral_summary, loop_latencies
    from mrsim.decentral.world import simulate
    from mrsim.evaluate import evaluate

    sim = simulate(sc, prepared, robot_rngs, server_rngs)
    result = evaluate(sc, prepared, sim, wall0)
    beliefs = belief_rows(sim)
    loops = loop_latencies(sim)
    dec = decentral_summary(sim, beliefs, loops)
    mesh = {"link": sc.mesh.link, "range_m": dec.pop("range_m"), "medium": sc.network.medium}
    robots = tuple(_delivery_by_holding(r, extra, sim).with_extra(decentral=extra)
                   for r, extra in zip(result.summary.robots, dec.pop("robots")))
    dec.pop("robot_names")
    summary = dataclasses.replace(result.summary, robots=robots).with_extra(
        architecture="decentralised", mesh=mesh, decentral=dec)
    result = dataclasses.replace(result, summary=summary)
    sim.tables = {"beliefs": beliefs, "loops": loops}
    return sim, result


def _delivery_by_holding(robot, extra: dict, sim):
    """A keyframe counts as delivered once another robot holds its global (the first to),
    however many copies the gossip sent; its latency is until then."""
    sent = {m.id for m in sim.recorder.messages
            if m.robot == robot.name and m.kind == "global" and m.t_sent_s is not None}
    return dataclasses.replace(robot, keyframes_sent=len(sent),
                               keyframes_delivered=extra["keyframes_shared"],
                               mean_delivery_latency_s=extra["keyframe_first_peer_latency_s"])


def write_decentral_files(out_dir: Path, sim) -> None:
    from mrsim.atomic import atomic_write_text
    from mrsim.outputs import _csv_text, _num

    out_dir.mkdir(parents=True, exist_ok=True)
    b = sim.tables["beliefs"]
    cols = ["t_s", "robot", "component", "optimiser", "keyframes_held", "loops_held",
            "robots_in_map", "team_ate_m"]
    atomic_write_text(out_dir / "beliefs.csv", _csv_text(cols, (
        [_num(r["t_s"], "{:.3f}")] + [r[c] for c in cols[1:-1]] + [_num(r["team_ate_m"])]
        for r in b)))
    lp = sim.tables["loops"]
    cols = ["verifier", "seq", "robot_a", "kf_a", "robot_b", "kf_b", "t_detected_s",
            "robots_knowing", "latency_all_s"]
    atomic_write_text(out_dir / "loop_knowledge.csv", _csv_text(cols, (
        [r[c] for c in cols[:6]] + [_num(r["t_detected_s"]), r["robots_knowing"],
                                    _num(r["latency_all_s"])] for r in lp)))
    mesh = sim.mesh
    atomic_write_text(out_dir / "mesh_contacts.csv", _csv_text(
        ["a", "b", "t_start_s", "t_end_s"],
        ([c.a, c.b, _num(c.t_start_s, "{:.3f}"), _num(c.t_end_s, "{:.3f}")]
         for c in mesh.contacts)))
    names = mesh.names
    rows = []
    for t, comps in mesh.component_log:
        for comp in comps:
            robots = [v for v in comp if v < mesh.n_robots]
            rows.append([_num(t, "{:.3f}"), " ".join(names[v] for v in comp),
                         names[min(robots)] if robots else ""])
    atomic_write_text(out_dir / "components.csv", _csv_text(
        ["t_s", "members", "optimiser"], rows))
    per: dict[tuple[str, int], int] = {}
    for t, relay, size in mesh.relay_log:
        per[(relay, int(t))] = per.get((relay, int(t)), 0) + size
    atomic_write_text(out_dir / "relayed.csv", _csv_text(
        ["relay", "t_s", "bytes"], ([r, t, n] for (r, t), n in sorted(per.items()))))
    atomic_write_text(out_dir / "mesh_messages.csv", _csv_text(
        ["src", "dst", "kind", "id", "size_bytes", "t_sent_s", "t_delivered_s", "path"],
        ([rec.robot, names[dst], rec.kind, rec.id, rec.size_bytes, _num(rec.t_sent_s),
          _num(rec.t_delivered_s), " ".join(names[v] for v in path)]
         for rec, dst, path in mesh.routes)))
