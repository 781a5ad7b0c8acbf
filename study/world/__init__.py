"""The simulated world: scene specs (``scenes/*.toml``), render primitives with exact ground truth, the headless
renderer, image features, the observers of the visual-control loop and the simulated robot.

May import :mod:`study.geometry` and :mod:`study.control`; never the experiments, output or CLI layers.
"""
