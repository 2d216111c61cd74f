"""The machine's geometry, shared by the loads and the plants: the platform's legs,
masses and robot mount (:mod:`machine.platform`, read from ``machine/data/platform.toml``),
the statics of the leg split (:mod:`machine.split`) and the platform's load case
(:mod:`machine.case`). It imports only the base layer.
"""
