"""Who optimises and what it sends: per connected component of the mesh, the lowest robot id
optimises its pose graph (as Swarm-SLAM) and sends every member its result.

A member's result holds, for every robot of the member's map group in the optimiser's graph
(the robots joined to it by accepted loops), that robot's odometry frame in the member's own
frame: ``T_m0_odom_j = inv(T_map_m0) @ T_map_odom_j``, ``T_map_m0`` being where the member's
odometry frame (its first keyframe) sits in the map. For the member itself this is exactly the
central server's drift correction (``Server.correction``); for the others it is where the
member believes they are. A member the optimiser has no keyframe of yet gets nothing.
"""

from __future__ import annotations

import numpy as np

from mrsim.decentral.wire import ResultMessage
from mrsim.messages import CorrectionMessage


def _odom_in_map(server, robot: int, kf: int) -> np.ndarray:
    return server.graph.pose(robot, kf) @ np.linalg.inv(
        server.state.keyframes[(robot, kf)].T_odom_body)


def results_for(server, optimiser: int, members, seq: int) -> list[tuple[int, ResultMessage]]:
    st, graph = server.state, server.graph
    out = []
    for m in members:
        if m not in st.first_kf:
            continue
        group = graph.group_of(m)
        inv_m0 = np.linalg.inv(_odom_in_map(server, m, st.first_kf[m]))
        corr = tuple(
            CorrectionMessage(j, seq, st.last_kf[j], int(group) if isinstance(group, int) else 0,
                              inv_m0 @ _odom_in_map(server, j, st.last_kf[j]))
            for j in sorted(st.last_kf) if graph.group_of(j) == group)
        out.append((m, ResultMessage(optimiser, m, corr)))
    return out
