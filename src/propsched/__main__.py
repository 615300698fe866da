"""``python -m propsched`` entry point."""

from propsched.cli import run

run()
