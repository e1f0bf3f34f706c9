"""The report's HTML: one self-contained page (styles inline, images as base64 data URIs)."""

from __future__ import annotations

import base64
import html
from collections.abc import Mapping, Sequence

from mrsim.experiments.report.figures import fmt
from mrsim.results import RobotSummary, RunSummary, field_name

CSS = """
body { font-family: -apple-system, "Segoe UI", Helvetica, Arial, sans-serif; margin: 0 auto;
       max-width: 1180px; padding: 1.5em 2em; color: #222; line-height: 1.45; }
h1 { font-size: 1.6em; margin-bottom: 0.2em; } h2 { font-size: 1.25em; margin-top: 1.8em;
     border-bottom: 1px solid #ddd; padding-bottom: 0.2em; }
.meta { color: #555; } .note { background: #f5f7fa; border-left: 4px solid #7a9cc6;
        padding: 0.6em 1em; margin: 0.8em 0; }
table { border-collapse: collapse; margin: 0.6em 0; font-size: 0.92em; }
th, td { border: 1px solid #ccc; padding: 0.25em 0.6em; text-align: right; }
th { background: #eef1f5; } td:first-child, th:first-child { text-align: left; }
img { max-width: 100%; height: auto; display: block; margin: 0.6em 0; }
.missing { color: #a33; font-style: italic; }
"""

ROBOT_COLUMNS = tuple((field_name(RobotSummary, name), header, digits) for name, header, digits in (
    ("sequence", "sequence", 0), ("ate_rmse_m", "ATE final (m)", 3),
    ("ate_rmse_m_online", "ATE online (m)", 3), ("ate_rmse_m_odom", "ATE odometry (m)", 3),
    ("keyframes", "keyframes", 0), ("keyframes_delivered", "delivered", 0),
    ("uplink_kbps", "uplink (kbit/s)", 1), ("downlink_bytes", "downlink (bytes)", 0),
    ("loops_intra", "intra loops", 0), ("loops_inter", "inter loops", 0),
    ("loops_rejected", "rejected", 0), ("loops_false", "false", 0),
    ("mean_delivery_latency_s", "mean latency (s)", 3),
))  # (RobotSummary field, header, digits)

SECTIONS = {
    "trajectories": (
        "Trajectories",
        ("Top view. Left: each robot's odometry alone; drift grows with distance travelled. "
         "Right: the final estimate after the server's loop closures and pose-graph optimisation, "
         "all robots under one alignment. Thin green lines are intra-robot loops, thick magenta "
         "lines inter-robot loops (they merge two robots' maps); a red dashed line is a loop the "
         "server accepted although the two places differ."),
    ),
    "animation": (
        "The run, animated",
        ("Robots move along their ground truth; each dot is a keyframe message on its way to the "
         "server (triangles: two-stage global signatures; small points: odometry poses), black "
         "diamonds are corrections coming back, grey squares requests for keyframes, red "
         "crosses lost messages. A slow "
         "link keeps dots in the air for longer, and with a latest-only send policy some "
         "keyframes are never sent at all."),
    ),
    "links": (
        "Links",
        ("Per robot uplink: the rate the robot offered and the rate the link delivered, how many "
         "bytes wait in the queue, and how many were dropped. Where the offered rate is above the "
         "capacity, the queue fills and messages wait or are dropped."),
    ),
    "latency": (
        "Keyframe latency",
        ("Time from a keyframe's creation to its arrival at the server. Loop closures and "
         "corrections can only use what has arrived, so long latencies delay the map's repair."),
    ),
}


# a decentralised run (no server): these texts replace the ones above, "mesh" is added
DECENTRAL_SECTIONS = {
    "trajectories": (
        "Trajectories",
        ("Top view. Left: each robot's odometry alone. Right: the team's final merged estimate "
         "(every robot's keyframes and every loop any robot verified, one optimisation), all "
         "robots under one alignment. Thin green lines are intra-robot loops, thick magenta "
         "lines inter-robot loops; a red dashed line is an accepted loop between different "
         "places."),
    ),
    "animation": (
        "The run, animated",
        ("No server: robots move along their ground truth; a dashed line joins two nodes while "
         "they are in radio range (who can talk to whom, re-evaluated as they move), the ring "
         "around a robot has the colour of the robot that optimises its connected component "
         "(one colour per component; components merge and split), black triangles are static "
         "relay radios. Messages travel from sender to receiver along the path the mesh routed "
         "them, hop by hop through relays, in the sender's colour (dots: keyframes answering a "
         "request; triangles: global signatures; small points: gossip hellos; stars: verified "
         "loops; diamonds: the optimiser's results). The table beside it gives each node's "
         "optimiser and the bytes it has relayed for others so far."),
    ),
    "links": (
        "Links",
        ("A mesh run has a link per ordered pair of nodes rather than an uplink per robot; "
         "its traffic is in the animation's table and the mesh section below."),
    ),
    "latency": (
        "Keyframe latency",
        ("Global signatures: from a keyframe's creation to its first arrival at another robot "
         "(gossip may send it on again). Keyframes: answers to a verifying robot's request."),
    ),
    "mesh": (
        "The mesh over time",
        ("Who could talk to whom (a bar while two nodes were in range), the connected components "
         "(coloured by the robot that optimised each), the bytes routed through each relay per "
         "second, and the error of where each robot believed its team was."),
    ),
}


def data_uri(data: bytes, mime: str) -> str:
    return f"data:{mime};base64,{base64.b64encode(data).decode('ascii')}"


def _table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    head = "".join(f"<th>{html.escape(h)}</th>" for h in header)
    body = "".join("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in r) + "</tr>"
                   for r in rows)
    return f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


def _cm(value) -> str:
    return fmt(value * 100, 1) if isinstance(value, (int, float)) else "—"


def summary_tables(summary: RunSummary) -> str:
    s = summary
    joint = [[label, fmt(value), _cm(value)] for label, value in (
        ("final", s.ate_rmse_m_joint), ("online", s.ate_rmse_m_joint_online),
        ("odometry only", s.ate_rmse_m_joint_odom))]
    loops = [[label, fmt(value)] for label, value in (
        ("loops accepted", s.loops_accepted), ("loops true", s.loops_true),
        ("loops false", s.loops_false), ("loops rejected", s.loops_rejected))
        if value is not None]
    robots = [[r.name or "?"] + [fmt(getattr(r, k), d) if d else fmt(getattr(r, k))
                                 for k, _, d in ROBOT_COLUMNS] for r in s.robots]
    from mrsim.experiments.report.data import kind_table

    header, kind_rows = kind_table(summary)
    kinds = [[str(c) if i < 2 else fmt(c, 1) if isinstance(c, float) else str(c)
              for i, c in enumerate(row)] for row in kind_rows]
    return (
        "<h3>Merged map (one alignment for all robots)</h3>"
        + _table(["ATE RMSE", "m", "cm"], joint)
        + (_table(["loops", "count"], loops) if loops else "")
        + "<h3>Per robot</h3>"
        + _table(["robot"] + [h for _, h, _ in ROBOT_COLUMNS], robots)
        + ("<h3>Messages by kind</h3><p>keyframe: features + 3D (two-stage: an answer to a "
           "request); global: a two-stage place-recognition signature; odometry: a pose alone; "
           "request and correction: from the server.</p>" + _table(header, kinds)
           if kinds else "")
    )


def _text(value, missing: str = "?") -> str:
    return html.escape(missing if value is None else str(value))


def meta_line(summary: RunSummary) -> str:
    s = summary
    ex = s.exchange
    parts = [
        f"descriptor <b>{_text(s.descriptor)}</b>",
        f"uplink <b>{_text(s.uplink_spec or None)}</b>",
        f"keyframes {fmt(s.keyframe_rate_hz, 1)} Hz",
        f"send policy {_text(s.send_policy)}",
        *([f"exchange <b>{_text(ex.strategy)}</b>, compression {_text(ex.compression)}"]
          if ex is not None else []),
        f"seed {_text(s.seed)}",
        f"{_text(s.dataset_source)} data",
        f"{fmt(s.sim_duration_s, 1)} s simulated in {fmt(s.wall_s, 1)} s",
    ]
    return " · ".join(parts)


def render(summary: RunSummary, images: Mapping[str, tuple[bytes, str] | None]) -> str:
    """The page: ``images`` maps a section name to ``(bytes, mime type)``, or None if missing."""
    title = f"mrsim run report — {summary.scenario or 'run'}"
    decentral = summary.extra.get("architecture") == "decentralised"
    sections = {**SECTIONS, **DECENTRAL_SECTIONS} if decentral else SECTIONS
    intro = ("Robots replay their sequences, pick keyframes and exchange them with the robots "
             "in radio range over a multi-hop mesh (no server): each robot detects and "
             "verifies loops on what it holds, and in each connected component the lowest "
             "robot id optimises the pose graph and sends the result to the others."
             if decentral else
             "Robots replay their sequences, pick keyframes and send them over "
             "emulated links to a central server, which detects loops, optimises one pose "
             "graph for all robots and sends corrections back.")
    parts = [
        "<!DOCTYPE html>", "<html lang='en'><head><meta charset='utf-8'>",
        f"<title>{html.escape(title)}</title><style>{CSS}</style></head><body>",
        f"<h1>{html.escape(title)}</h1>", f"<p class='meta'>{meta_line(summary)}</p>",
        (f"<p class='note'>{intro} ATE is the root-mean-square distance between "
         "the estimate and the ground truth after a rigid alignment.</p>"),
        "<h2>Summary</h2>", summary_tables(summary),
    ]
    for key, (heading, text) in sections.items():
        parts += [f"<h2>{html.escape(heading)}</h2>", f"<p>{html.escape(text)}</p>"]
        image = images.get(key)
        if image is None:
            parts.append("<p class='missing'>Not recorded in this run.</p>")
        else:
            data, mime = image
            parts.append(f"<img alt='{html.escape(heading)}' src='{data_uri(data, mime)}'>")
    parts.append("</body></html>")
    return "\n".join(parts)
