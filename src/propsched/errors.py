"""User-facing errors: the CLI prints them as one line and exits with code 2."""

from __future__ import annotations

import re
from collections.abc import Mapping

#: ``value`` of an error that does not state the offending value
NOT_GIVEN = object()


class UserError(Exception):
    """A mistake in the user's input (file, argument, value) with a message saying how to fix it.

    A library error speaks the library's vocabulary: it names the Python arguments or file
    fields at fault (``rpm_min``, ``beta75_max_rad``, ``orders``) in its message and lists
    them in ``parameters`` (the first is ``parameter``); ``value`` is the offending value,
    ``file``/``row``/``column`` where in a user file, ``fix`` what to do. An edge that knows
    the parameters by other names (the CLI's flags, ``propsched.commands.flags.FLAGS``)
    restates the message in its vocabulary with :meth:`renamed`.
    """

    def __init__(self, message: str = "", *, parameters: tuple[str, ...] | str = (),
                 value=NOT_GIVEN, file=None, row: int | None = None,
                 column: str | None = None, fix: str | None = None):
        super().__init__(message)
        self.parameters = (parameters,) if isinstance(parameters, str) else tuple(parameters)
        self.value = value
        self.file = None if file is None else str(file)
        self.row = None if row is None else int(row)
        self.column = column
        self.fix = fix

    @property
    def parameter(self) -> str | None:
        """The (first) parameter at fault, None when the error names none."""
        return self.parameters[0] if self.parameters else None

    def renamed(self, names: Mapping[str, str]) -> UserError:
        """The same error (same class and fields) with every parameter it names that
        ``names`` maps written as its mapped name, in the message and in ``fix``, e.g.
        ``{"rpm_min": "--rpm-min"}``: whole words (or names joined by ``/``) only, not
        inside a path or file name (``runs/out``, ``out.csv``) and not inside single quotes
        (quoted input or file syntax such as ``'# blades = N'``)."""
        wanted = {p: names[p] for p in self.parameters if p in names}

        def rename(text: str | None) -> str | None:
            if text is None or not wanted:
                return text
            words = "|".join(re.escape(p) for p in sorted(wanted, key=len, reverse=True))
            # a name, or names joined by "/" (rpm_min/rpm_max), not part of a longer path
            group = re.compile(rf"(?<![\w/\\.-])((?:{words})(?:/(?:{words}))*)"
                               rf"(?![\w/\\-]|\.\w)")

            def restate(m: re.Match) -> str:
                return "/".join(wanted[p] for p in m[1].split("/"))

            parts = re.split(r"('[^'\n]*')", text)  # odd parts: quoted, kept as they are
            return "".join(part if k % 2 else group.sub(restate, part)
                           for k, part in enumerate(parts))

        out = type(self).__new__(type(self))  # not copy.copy: subclasses take other arguments
        out.__dict__.update(self.__dict__)
        out.args = (rename(str(self)),)
        out.parameters = tuple(names.get(p, p) for p in self.parameters)
        out.fix = rename(self.fix)
        return out


class InternalError(Exception):
    """A bug in propsched (not the user's input): the CLI reports it with exit code 1."""


class InputWarning(UserWarning):
    """Something in a user's input that propsched accepts but the user should know about (a
    column it ignores, say): the CLI prints it as one line ``propsched: warning: ...``.
    ``parameters``: the library parameters its text names, which the CLI restates with its
    flags as it does a :class:`UserError`'s (set on the instance warned with)."""

    parameters: tuple[str, ...] = ()
