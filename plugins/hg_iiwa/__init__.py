"""The KUKA LBR iiwa through FRI: the `iiwa` robot driver and a simulated Sunrise controller.

The client: ``fri.proto`` / ``fri_pb2`` (the wire schema), ``messages`` (typed messages),
``codec`` (bytes <-> messages, both framings), ``session`` (the client state machine),
``transport`` (the UDP socket), ``options`` and ``driver`` (the `iiwa` plugin), ``latency``.
The controller side, for dry runs and tests: ``controller_sim`` (the runner) with
``sim_config``, ``sim_session`` (quality and life cycle), ``sim_link`` (socket and faults),
``sim_stats``, ``sim_backend``; ``sim_mujoco`` backs it with the MuJoCo simulation and is the
only module here that imports MuJoCo. See docs/fri.md.
"""
