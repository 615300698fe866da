"""mkdocs hook: the CLI reference page written at build time from propsched's own argparse
parser (``propsched.commands.main.build_parser``), so that the page cannot drift from the
options. A page containing the line ``<!-- cli-reference -->`` gets, in its place, the
``--help`` text of ``propsched`` and of every subcommand."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

MARKER = "<!-- cli-reference -->"
SRC = Path(__file__).resolve().parents[2] / "src"


def _parsers():
    if str(SRC) not in sys.path:  # the checkout's package when propsched is not installed
        sys.path.insert(0, str(SRC))
    from propsched.commands.main import SUBCOMMANDS, build_parser

    yield "propsched", build_parser(None)
    for name in SUBCOMMANDS:
        parser = build_parser(name)
        sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
        yield f"propsched {name}", sub.choices[name]


def cli_reference() -> str:
    """Markdown: one section per (sub)command with its ``--help`` text, 100 columns wide."""
    old = os.environ.get("COLUMNS")
    os.environ["COLUMNS"] = "100"  # argparse wraps to the terminal width: fix it
    try:
        parts = [f"## `{prog}`\n\n```text\n{parser.format_help().rstrip()}\n```\n"
                 for prog, parser in _parsers()]
    finally:
        if old is None:
            os.environ.pop("COLUMNS", None)
        else:
            os.environ["COLUMNS"] = old
    return "\n".join(parts)


def on_page_markdown(markdown, page, config, files, **kwargs):
    if MARKER in markdown:
        return markdown.replace(MARKER, cli_reference())
    return markdown
