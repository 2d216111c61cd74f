"""Exception hierarchy shared by every package of the project.

Every error a user can cause by bad input derives from :class:`RbsHsdError`, so the
CLI can print it as one line and exit with code 2. Each subclass also derives from
the built-in exception a Python user would expect (``ValueError`` and friends), so
``except ValueError`` keeps working in notebooks.
"""

from __future__ import annotations


class RbsHsdError(Exception):
    """Base class of all input and model errors raised by rbs-hsd.

    Its message is always one line: a message that quotes another library's text (a CSV
    parser's, an XML parser's) keeps its words, with every line break and run of
    whitespace turned into one space.
    """

    def __str__(self) -> str:
        return " ".join(super().__str__().split())


class InputFileError(RbsHsdError, ValueError):
    """A file (CSV, TOML, URDF) is missing, malformed, or has bad values.

    The message names the file and the problem.
    """


class ModelError(RbsHsdError, ValueError):
    """A robot model is unusable (no mass, invalid inertia, missing frame, ...)."""


class LimitError(RbsHsdError, ValueError):
    """A trajectory or command breaks a limit (joint range, speed, acceleration, 0-10 V)."""


class ParameterError(RbsHsdError, ValueError):
    """A physical parameter is non-physical or outside its rated range."""


class SolverError(RbsHsdError, RuntimeError):
    """A numerical solver failed; the message says where (time reached) and why."""


class DesignError(RbsHsdError, ValueError):
    """A controller or estimator design is impossible as asked (not stabilisable, ...)."""
