"""The paper's mathematics: pure functions, numpy in and numpy out.

Nothing in this package imports a socket, clock, file, logger, rerun, MuJoCo or Pinocchio
(``tests/test_core_purity.py`` proves it).
"""
