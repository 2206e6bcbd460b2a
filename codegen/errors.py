"""Exception hierarchy of tflm-codegen.

Every error a user can cause ends as one line on stderr (``error: ...``) and exit
status 2; the classes subclass built-ins so callers can also catch them generically.
"""

__all__ = ["ConfigError", "DesignError", "TflmError", "one_line"]


class TflmError(Exception):
    """Base of every error the command line reports as a one-line message."""


class ConfigError(TflmError, ValueError):
    """A configuration value is missing, malformed or out of range.

    Parameters
    ----------
    path : str
        Dotted key path of the offending value, e.g. ``observer.points[1]``.
    problem : str
        What is wrong with the value.
    allowed : str
        What would be accepted instead.
    """

    def __init__(self, path: str, problem: str, allowed: str) -> None:
        self.path = path
        self.problem = problem
        self.allowed = allowed
        super().__init__(f"{path}: {problem}; {allowed}")


class DesignError(TflmError, ArithmeticError):
    """The observer design is unusable (unobservable or unstable); no code may be emitted."""


def one_line(text: str) -> str:
    """``text`` with every non-printable character (a line break above all) written as its
    Python escape, e.g. ``\\n``: a message or comment built from user input stays one line."""
    return "".join(c if c.isprintable() else c.encode("unicode_escape").decode("ascii")
                   for c in text)
