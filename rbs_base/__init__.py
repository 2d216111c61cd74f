"""The base layer: the project's error classes (:mod:`rbs_base.errors`) and physical
constants (:mod:`rbs_base.constants`), below every domain package (docs/architecture.md).
"""
