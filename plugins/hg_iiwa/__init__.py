"""The KUKA LBR iiwa through FRI: the `iiwa` robot driver and a simulated Sunrise controller.

Modules: ``fri.proto`` / ``fri_pb2`` (the wire schema), ``messages`` (typed messages),
``codec`` (bytes <-> messages, both framings), ``session`` (the client state machine),
``transport`` (the UDP socket), ``driver`` (the `iiwa` plugin), ``controller_sim`` and its
parts (the controller side, for dry runs and tests; ``sim_mujoco`` backs it with the MuJoCo
simulation and is the only module here that imports MuJoCo). See docs/fri.md.
"""
