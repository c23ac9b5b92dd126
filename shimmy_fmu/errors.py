"""The exception hierarchy of shimmy-fmu.

Every error the toolkit raises on purpose derives from :class:`ShimmyError`, so a
caller (and the CLI, which turns them into one line on stderr and exit status 2)
can catch them all at once.  Messages name the object, the value received and what
is allowed, e.g. ``parameter 'V' = -1.0 is outside (0, inf) (model delay-tyre)``.
"""

from __future__ import annotations


class ShimmyError(Exception):
    """Base of every error raised on purpose by shimmy-fmu."""


class DeclarationError(ShimmyError):
    """A model declaration is incomplete or inconsistent.

    ``problems`` lists every problem found, so that all can be fixed at once.
    """

    def __init__(self, model: str, problems: list[str]):
        self.model = model
        self.problems = list(problems)
        lines = "\n  - ".join(self.problems)
        super().__init__(f"declaration of model '{model}' has {len(problems)} problem(s):\n  - {lines}")


class ParameterError(ShimmyError, ValueError):
    """A parameter, state or input name or value is not acceptable."""


class UnknownModelError(ShimmyError, KeyError):
    """No model of that name is registered."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0])


class AnalysisError(ShimmyError, RuntimeError):
    """An analysis could not be carried out at the requested point (no equilibrium,
    no convergence, no crossing in range ...).  The message says what to try."""
