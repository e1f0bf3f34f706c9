"""Decentralised teams (``architecture: decentralised``): robots that exchange with each other
over a multi-hop mesh, with no central server (the architecture of Swarm-SLAM, Kimera-Multi,
D2SLAM).

One job per module: ``spec`` (the ``mesh`` scenario section), ``mesh`` (true positions, who
can talk to whom over time, routes over netmodels links), ``wire`` (the messages only a mesh
sends), ``gossip`` (summary vectors: what each robot holds and sends a peer), ``peer`` (a
robot's own server: the central server's algorithms on what it has received), ``agent`` (the
per-robot SimPy process), ``election`` (the lowest robot of a component optimises and shares
the result), ``world`` (build and run the team), ``metrics`` (beliefs over time, bytes
relayed, loop latency), ``run`` (simulate, evaluate, write the mesh's files).
"""
