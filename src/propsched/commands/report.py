"""``propsched report RUN_DIR``: one self-contained HTML page of a run folder
(:func:`propsched.report.build_report`)."""

from __future__ import annotations

import argparse
from pathlib import Path

from propsched.io import check_output_file, write_text_atomic


def add_arguments(p) -> None:
    """The options of ``propsched report`` on its subparser ``p``."""
    p.add_argument("run_dir", help="output folder of design, campbell and/or schedule")
    p.add_argument("--out", default=None, help="HTML file (default RUN_DIR/report.html)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from propsched.report import build_report  # pandas: not for `report --help`

    out = check_output_file(Path(args.out) if args.out else Path(args.run_dir) / "report.html",
                            example="report.html")
    write_text_atomic(out, build_report(args.run_dir))
    print(f"wrote {out}")
    return 0
