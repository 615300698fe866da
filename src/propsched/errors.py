"""User-facing errors: the CLI prints them as one line and exits with code 2."""

from __future__ import annotations

import re
from collections.abc import Mapping


class UserError(Exception):
    """A mistake in the user's input (file, option, value) with a message saying how to fix it.

    A library error names the library's own parameters (``rpm_min``, ``beta75_max_rad``) and
    lists them in ``parameters``; an edge that knows them by other names (the CLI's flags)
    restates the message in its vocabulary with :meth:`renamed`.
    """

    def __init__(self, message: str = "", *, parameters: tuple[str, ...] = ()):
        super().__init__(message)
        self.parameters = tuple(parameters)

    def renamed(self, names: Mapping[str, str]) -> UserError:
        """The same error with every parameter it names that ``names`` maps written as its
        mapped name (whole words only), e.g. ``{"rpm_min": "--rpm-min"}``."""
        text = str(self)
        for p in self.parameters:
            if p in names:
                text = re.sub(rf"(?<![\w-]){re.escape(p)}(?![\w-])", names[p], text)
        return UserError(text, parameters=tuple(names.get(p, p) for p in self.parameters))


class InternalError(Exception):
    """A bug in propsched (not the user's input): the CLI reports it with exit code 1."""
