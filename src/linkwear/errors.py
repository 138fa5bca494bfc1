"""Exceptions raised by linkwear: bad input, and linkages that cannot assemble."""


class LinkwearError(Exception):
    """Base class of every error that linkwear raises on purpose."""


class InvalidInputError(LinkwearError, ValueError):
    """An argument, option or description file has a bad value; the message names it and the fix.

    ``parameter`` is the name of the parameter at fault, where there is one (see :mod:`linkwear.validate`)."""

    def __init__(self, message, parameter: str | None = None):
        super().__init__(message)
        self.parameter = parameter


class AssemblyError(LinkwearError):
    """A design that the caller asked to be strict about does not assemble at every crank angle."""

    def __init__(self, message, failure=None):
        super().__init__(message)
        self.failure = failure
