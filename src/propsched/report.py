"""``propsched report RUN_DIR``: one self-contained HTML page (figures embedded as base64 PNG)
with the headline numbers, tables and figures of a design, campbell and/or schedule output
folder (searched recursively, so a folder holding several runs gives one page)."""

from __future__ import annotations

import base64
import html
import os
from pathlib import Path

import pandas as pd

from propsched.errors import UserError
from propsched.io import check_size, read_json

MAX_TABLE_ROWS = 120  # longer CSVs are shown head and tail

#: figure file stem -> (order, caption); the order follows the paper's figure numbers (its
#: Figs. 21 and 22 are the Campbell diagrams), so design, blade dynamics and schedule figures
#: read in that sequence
FIGURES = {
    "fig05_ptoc_diameter_blades": (5, "Fig. 5 - top-of-climb power over diameter and blade "
                                      "count (hatched: a constraint fails)"),
    "fig06_ptoff_diameter_blades": (6, "Fig. 6 - take-off power over diameter and blade count"),
    "fig07_ptoc_diameter_hub": (7, "Fig. 7 - top-of-climb power over diameter and hub ratio"),
    "fig08_ptoff_diameter_hub": (8, "Fig. 8 - take-off power over diameter and hub ratio"),
    "fig09_pareto": (9, "Fig. 9 - Pareto front of the design study, selected design"),
    "fig10_twist": (10, "Fig. 10 - twist distribution of the selected design"),
    "fig11_chord": (11, "Fig. 11 - chord distribution of the selected design"),
    "fig12_blade": (12, "Fig. 12 - 3-D view of the selected blade"),
    "fig13_altitude": (13, "Fig. 13 - mission altitude"),
    "fig14_velocity": (14, "Fig. 14 - mission flight speed"),
    "fig15_thrust": (15, "Fig. 15 - required thrust per engine"),
    "fig16_rpm": (16, "Fig. 16 - rpm schedules, multi-rpm vs three-speed"),
    "fig17_power_economy": (17, "Fig. 17 - shaft power and per-step saving"),
    "fig18_eta": (18, "Fig. 18 - propeller efficiency"),
    "fig19_ct_cp": (19, "Fig. 19 - thrust and power coefficients"),
    "fig20_beta75": (20, "Fig. 20 - blade angle at 75 % radius"),
    "campbell": (21, "Fig. 21 - Campbell diagram and no-go rpm bands"),
    "campbell_zoom": (22, "Fig. 22 - Campbell diagram, zoomed rpm window"),
    "fig23_rpm_nogo": (23, "Fig. 23 - rpm schedules with the no-go bands enforced"),
    "fig24_power_economy_nogo": (24, "Fig. 24 - power and per-step saving, no-go bands "
                                     "enforced"),
    "fig_power_map": (25, "Power map (not in the paper): each step's power over rpm relative "
                          "to its optimum, every schedule's rpm, the 1 % / 3 % intervals and "
                          "the no-go bands"),
}
#: figures written once per fixed-rpm baseline: file-name prefix -> (order, caption of
#: the baseline named by the rest of the name)
FIGURE_FAMILIES = {
    "fig17_power_economy_": (17, "Fig. 17 - shaft power and per-step saving, multi-rpm vs "
                                 "the fixed-rpm baseline '{}'"),
}


def figure_entry(stem: str) -> tuple[int, str] | None:
    """(order, caption) of the figure file ``stem`` (:data:`FIGURES`, then
    :data:`FIGURE_FAMILIES`), or None for a figure the report does not know."""
    if stem in FIGURES:
        return FIGURES[stem]
    for prefix, (order, caption) in FIGURE_FAMILIES.items():
        if stem.startswith(prefix) and len(stem) > len(prefix):
            return order, caption.format(stem[len(prefix):])
    return None

#: summary.json keys -> the label of the headline table
LABELS = {
    "energy_saving_unconstrained_percent": "energy saving multi vs three-speed, no bands [%]",
    "energy_saving_constrained_percent": "energy saving multi vs three-speed, no-go bands "
                                         "enforced [%]",
    "max_step_saving_constrained_percent": "largest per-step power saving, bands enforced [%]",
    "peak_power_saving_percent": "peak-power saving [%]",
}
MAX_LIST_ITEMS = 12  # longer JSON lists (per-step arrays) are summarised by count and range

STYLE = """
body{font-family:system-ui,sans-serif;margin:2em auto;max-width:1200px;color:#222}
h1{border-bottom:2px solid #345}h2{margin-top:2em;color:#345}
table{border-collapse:collapse;font-size:12px;margin:0.5em 0}
td,th{border:1px solid #ccc;padding:2px 6px;text-align:right}th{background:#eef}
figure{display:inline-block;margin:0.5em;vertical-align:top}
figure img{max-width:560px;border:1px solid #ddd}figcaption{font-size:12px;color:#555}
.kv td:first-child{text-align:left;font-weight:bold}
details{margin:0.5em 0}
"""


def _flatten(prefix: str, value, out: list[tuple[str, str]]) -> None:
    if isinstance(value, dict):
        for k, v in value.items():
            _flatten(f"{prefix}.{k}" if prefix else str(k), v, out)
    elif isinstance(value, list) and value and isinstance(value[0], dict):
        for i, v in enumerate(value):
            _flatten(f"{prefix}[{i}]", v, out)
    else:
        if isinstance(value, float):
            text = f"{value:.6g}"
        elif isinstance(value, list) and len(value) > MAX_LIST_ITEMS:
            nums = [v for v in value if isinstance(v, (int, float)) and not isinstance(v, bool)]
            text = (f"[{len(value)} values, {min(nums):.6g} .. {max(nums):.6g}]" if nums
                    else f"[{len(value)} values]")
        elif isinstance(value, list):
            text = ", ".join(f"{v:.6g}" if isinstance(v, float) else str(v) for v in value)
        else:
            text = str(value)
        out.append((prefix, text))


def _rows(pairs) -> str:
    return "".join(f"<tr><td>{html.escape(str(k))}</td><td>{html.escape(str(v))}</td></tr>"
                   for k, v in pairs)


def _fmt(v) -> str:
    return f"{v:.4g}" if isinstance(v, float) else str(v)


def _headline(data: dict) -> str:
    """Key figures of the summaries propsched writes (schedule, design, no-go bands)."""
    pairs: list[tuple[str, str]] = []
    if data.get("format") == "propsched.schedule":
        for mode, entry in data.get("modes", {}).items():
            pairs.append((f"{mode}: energy [kWh]", _fmt(entry.get("energy_kWh"))))
            pairs.append((f"{mode}: peak power [kW]", _fmt(entry.get("peak_power_kW"))))
            if "levels" in entry:
                pairs.append((f"{mode}: rpm levels", ", ".join(
                    f"{k} {v:.0f}" for k, v in entry["levels"].items())))
        comp = data.get("comparison") or {}
        for key, label in LABELS.items():
            if key in comp:
                pairs.append((label, f"{comp[key]:.2f}"))
        for band in data.get("band_costs", []):
            pairs.append((f"band {band['rpm_min']:.0f}-{band['rpm_max']:.0f} rpm "
                          f"({band['mode']})", f"{band['cost_kWh']:.4g} kWh"))
    elif "n_pareto" in data and "selected" in data:
        pairs += [("evaluations", data.get("n_evaluations")),
                  ("feasible evaluations", data.get("n_feasible_evaluations")),
                  ("front size", data["n_pareto"]), ("wall time [s]", data.get("wall_seconds"))]
        pairs += [(f"selected: {k}", _fmt(v)) for k, v in data["selected"].items()
                  if not isinstance(v, (list, dict))]
    elif "bands" in data and "margin" in data:
        pairs += [(f"band {b['rpm_min']:.0f}-{b['rpm_max']:.0f} rpm",
                   f"{b.get('mode')} x EO {b.get('engine_order')}") for b in data["bands"]]
        if not data["bands"]:
            pairs.append(("no-go bands", "none"))
    return f"<table class='kv'>{_rows(pairs)}</table>" if pairs else ""


def _json_section(path: Path, root: Path) -> str:
    data = read_json(path)
    if not isinstance(data, dict):  # not one of propsched's summaries: shown as one value
        data = {"value": data}
    if path.name == "design.json" or data.get("format") == "propsched.propeller":
        data = {k: v for k, v in data.items() if k != "sections"}
    rows: list[tuple[str, str]] = []
    _flatten("", data, rows)
    return (f"<h3>{html.escape(str(path.relative_to(root)))}</h3>{_headline(data)}"
            f"<details><summary>all fields</summary><table class='kv'>{_rows(rows)}</table>"
            "</details>")


def _csv_section(path: Path, root: Path) -> str:
    try:
        frame = pd.read_csv(check_size(path, "csv"), comment="#")
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
        raise UserError(f"{path}: cannot read as CSV ({exc})") from None
    shown = frame
    note = ""
    if len(frame) > MAX_TABLE_ROWS:
        half = MAX_TABLE_ROWS // 2
        shown = pd.concat([frame.head(half), frame.tail(half)])
        note = f" (first and last {half} of {len(frame)} rows)"
    table = shown.to_html(index=False, float_format=lambda x: f"{x:.5g}", border=0)
    name = html.escape(str(path.relative_to(root)))
    return (f"<details><summary><b>{name}</b> — {len(frame)} rows x {frame.shape[1]} "
            f"columns{note}</summary>{table}</details>")


def _figure_order(path: Path) -> int:
    return (figure_entry(path.stem) or (99, ""))[0]


#: the first bytes of every PNG file; a ``.png`` without them is not embedded
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
#: largest figure embedded [bytes] (propsched's own are < 1 MB)
MAX_FIGURE_BYTES = 20_000_000


def _figure(path: Path, root: Path) -> str:
    name = html.escape(str(path.relative_to(root)))
    raw = path.read_bytes() if path.stat().st_size <= MAX_FIGURE_BYTES else b""
    if not raw.startswith(PNG_SIGNATURE):
        return f"<p><small>{name}: not a PNG image of propsched (skipped)</small></p>"
    data = base64.b64encode(raw).decode()
    caption = (figure_entry(path.stem) or (99, path.stem.replace("_", " ")))[1]
    return (f"<figure><img src='data:image/png;base64,{data}' alt='{name}'>"
            f"<figcaption>{html.escape(caption)}<br><small>{name}</small></figcaption>"
            "</figure>")


def run_files(root: Path) -> list[Path]:
    """The regular files under ``root`` the report may show: found without following
    symbolic links (a linked file or folder is skipped, so nothing outside the run folder is
    read), hidden files and folders and the design study's private ``checkpoints`` left out."""
    out = []
    for folder, dirs, files in os.walk(root, followlinks=False):
        dirs[:] = sorted(d for d in dirs if not d.startswith(".") and d != "checkpoints"
                         and not os.path.islink(os.path.join(folder, d)))
        for name in files:
            path = Path(folder, name)
            if not name.startswith(".") and not path.is_symlink() and path.is_file():
                out.append(path)
    return out


def build_report(run_dir: str | Path) -> str:
    """The HTML text of the report of ``run_dir``."""
    root = Path(run_dir)
    if not root.is_dir():
        raise UserError(f"run folder not found: {root}")
    found = run_files(root)

    def results(suffix):
        return sorted(p for p in found if p.suffix == suffix)

    jsons, csvs, pngs = results(".json"), results(".csv"), results(".png")
    # figures in the paper's order (design, blade dynamics, schedule), runs in separate
    # folders kept apart, each folder placed by its first figure
    first = {}
    for p in pngs:
        first[p.parent] = min(first.get(p.parent, 99), _figure_order(p))
    pngs.sort(key=lambda p: (first[p.parent], str(p.parent), _figure_order(p), p.name))
    if not (jsons or csvs or pngs):
        raise UserError(f"{root}: no results (JSON, CSV or PNG files) to report; run design, "
                        "campbell or schedule with an out folder first", parameters=("out",),
                        file=root)
    # headline files first: summaries, then the rest
    jsons.sort(key=lambda p: (p.name != "summary.json", str(p)))
    parts = [f"<h1>propsched report: {html.escape(str(root))}</h1>"]
    if jsons:
        parts.append("<h2>Headline numbers</h2>")
        parts += [_json_section(p, root) for p in jsons]
    if pngs:
        parts.append("<h2>Figures</h2>")
        parts += [_figure(p, root) for p in pngs]
    if csvs:
        parts.append("<h2>Tables</h2>")
        parts += [_csv_section(p, root) for p in csvs]
    return ("<!DOCTYPE html><html><head><meta charset='utf-8'><title>propsched report</title>"
            f"<style>{STYLE}</style></head><body>{''.join(parts)}</body></html>\n")
