"""The HTML report of a real run folder (a small schedule with no-go bands and a small design
study, run here through the CLI): every figure embedded, every table shown, and the headline
numbers read from the summaries those runs wrote, so a change of the summary format that the
report does not follow fails here."""

import base64
import html
import json
import re

import pandas as pd
import pytest
from schedule_cases import DATA, write_nogo

from propsched.commands.main import main
from propsched.errors import UserError
from propsched.report import FIGURES, LABELS, MAX_LIST_ITEMS, build_report, figure_entry

ROWS = [("takeoff", 0, 47.3, 11137.3), ("climb", 600, 75, 7000), ("climb", 1800, 95, 5200),
        ("cruise", 3048, 114.15, 3300), ("cruise", 3048, 114.15, 3250),
        ("descent", 700, 100.21, 1417), ("descent", 370, 74.53, 1445.9),
        ("hold", 300, 75, 2790)]
STEPS = 2 * len(ROWS)  # more than MAX_LIST_ITEMS: per-step arrays get summarised
BANDS = ((1580.0, 1620.0), (1660.0, 1720.0))


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    root = tmp_path_factory.mktemp("report")
    mission = root / "mission.csv"
    lines = ["step,phase,altitude_m,velocity_mps,thrust_N"]
    lines += [f"{k + 1},{p},{h},{v},{t}" for k, (p, h, v, t) in enumerate(ROWS + ROWS)]
    mission.write_text("\n".join(lines) + "\n")
    nogo = write_nogo(root / "nogo.json", BANDS)
    run = root / "run"
    assert main(["schedule", str(mission), "--propeller", str(DATA / "test_propeller.json"),
                 "--nogo", str(nogo), "--out", str(run / "schedule"),
                 "--baseline", "optimal", "--levels", "climb=2450,cruise=2000,descent=1700"]) == 0
    assert main(["design", "--algorithms", "nsga2", "--seeds", "1", "--pop", "16", "--gen",
                 "4", "--seed", "1", "--out", str(run / "design")]) == 0
    return run


def _row(key: str, value: str) -> str:
    return f"<tr><td>{html.escape(key)}</td><td>{html.escape(value)}</td></tr>"


def test_every_figure_is_embedded_and_every_table_listed(run_dir):
    page = build_report(run_dir)
    pngs = sorted(run_dir.rglob("*.png"))
    assert len(pngs) >= 10
    for png in pngs:  # embedded, not linked
        assert base64.b64encode(png.read_bytes()).decode() in page, png.name
    # no linked figure or remote resource (base64 payloads dropped first: any 4-letter
    # sequence, "http" too, occurs in them by chance)
    text = re.sub(r"base64,[A-Za-z0-9+/=]+", "base64,", page)
    assert "src='fig" not in text and "http" not in text
    for csv in run_dir.rglob("*.csv"):
        if "checkpoints" in csv.parts:
            assert str(csv.relative_to(run_dir)) not in page  # private checkpoint files
            continue
        frame = pd.read_csv(csv)
        assert (f"<b>{csv.relative_to(run_dir)}</b> — {len(frame)} rows x {frame.shape[1]} "
                "columns") in page


def test_figures_have_captions_and_the_paper_order(run_dir):
    """Captions say what a figure shows; design figures (fig05-12) come before the schedule's
    (fig13-24) although 'design' < 'schedule' is not what orders them: the figure numbers do."""
    page = build_report(run_dir)
    shown = [stem for stem in FIGURES if f"{stem}.png" in page]
    assert {"fig05_ptoc_diameter_blades", "fig24_power_economy_nogo"} <= set(shown)
    positions = [page.index(html.escape(FIGURES[stem][1])) for stem in shown]
    assert positions == sorted(positions)


def test_every_figure_of_the_runs_has_a_caption(run_dir):
    """Every PNG the runs wrote, the power map and each baseline's fig17 included, has a
    registered caption (none falls back to its file name)."""
    pngs = sorted(run_dir.rglob("*.png"))
    assert {"fig_power_map.png", "fig17_power_economy_levels.png"} <= {p.name for p in pngs}
    for p in pngs:
        assert figure_entry(p.stem) is not None, p.name
    order, caption = figure_entry("fig17_power_economy_levels")
    assert order == 17 and "baseline 'levels'" in caption
    page = build_report(run_dir)
    assert html.escape(caption) in page and html.escape(FIGURES["fig_power_map"][1]) in page


def test_report_of_a_folder_of_commented_mission_csvs(tmp_path):
    """The bundled missions folder: its CSVs start with '#' comment lines."""
    from pathlib import Path

    missions = Path(__file__).resolve().parents[1] / "missions"
    page = build_report(missions)
    assert "<b>reference_103.csv</b> — 103 rows x 5 columns" in page


def test_schedule_headline_follows_the_real_summary(run_dir):
    page = build_report(run_dir)
    summary = json.loads((run_dir / "schedule" / "summary.json").read_text())
    assert set(summary["modes"]) == {"multi", "three"}
    for mode, entry in summary["modes"].items():
        assert _row(f"{mode}: energy [kWh]", f"{entry['energy_kWh']:.4g}") in page
        assert _row(f"{mode}: peak power [kW]", f"{entry['peak_power_kW']:.4g}") in page
    levels = summary["modes"]["three"]["levels"]
    assert len(levels) == 3  # the conventional 3-speed schedule
    assert _row("three: rpm levels", ", ".join(f"{k} {v:.0f}" for k, v in levels.items())) in page
    comparison = summary["comparison"]
    for key, label in LABELS.items():  # readable labels with units, not the raw keys
        assert _row(label, f"{comparison[key]:.2f}") in page
        assert key.replace("_", " ") not in page
    costs = summary["band_costs"]
    assert len(costs) == 2 * len(BANDS)  # each band in each mode
    for c in costs:
        assert _row(f"band {c['rpm_min']:.0f}-{c['rpm_max']:.0f} rpm ({c['mode']})",
                    f"{c['cost_kWh']:.4g} kWh") in page
    # per-step arrays are summarised by count and range, not dumped
    per_step = comparison["per_step_difference_constrained_percent"]
    assert len(per_step) == STEPS > MAX_LIST_ITEMS
    assert f"[{STEPS} values, {min(per_step):.6g} .. {max(per_step):.6g}]" in page


def test_design_headline_follows_the_real_summary(run_dir):
    page = build_report(run_dir)
    summary = json.loads((run_dir / "design" / "summary.json").read_text())
    assert _row("evaluations", str(summary["n_evaluations"])) in page
    assert _row("feasible evaluations", str(summary["n_feasible_evaluations"])) in page
    assert _row("front size", str(summary["n_pareto"])) in page
    for key in ("P_TOC_kW", "P_Toff_kW"):
        assert _row(f"selected: {key}", f"{summary['selected'][key]:.4g}") in page
    # the selected propeller's section table is left out (it is in design.json)
    assert "sections[0]" not in page


def test_report_command_writes_html_and_rejects_empty_or_missing_folder(run_dir, tmp_path,
                                                                        capsys):
    out = tmp_path / "page.html"
    assert main(["report", str(run_dir), "--out", str(out)]) == 0
    assert out.read_text() == build_report(run_dir)
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(UserError, match="no results"):
        build_report(empty)
    capsys.readouterr()
    assert main(["report", str(tmp_path / "missing")]) == 2
    assert "run folder not found" in capsys.readouterr().err


SECRET = "root:$6$secret-hash:19000:0:99999:7:::"


def test_report_never_follows_links_out_of_the_run_folder(tmp_path):
    """Issue 25 case 6: a PNG, JSON or CSV that is a symbolic link (to a file outside the
    folder), a linked folder, and a file named .png that is no PNG never reach the HTML."""
    outside = tmp_path / "outside"
    (outside / "sub").mkdir(parents=True)
    secret = outside / "passwd"
    secret.write_text(SECRET + "\n")
    (outside / "sub" / "summary.json").write_text(json.dumps({"secret": SECRET}))
    (outside / "sub" / "t.csv").write_text(f"a\n{SECRET}\n")
    run = tmp_path / "run"
    run.mkdir()
    (run / "ok.csv").write_text("a,b\n1,2\n")
    for name in ("x.png", "y.json", "z.csv"):
        (run / name).symlink_to(secret)
    (run / "linked").symlink_to(outside / "sub")
    (run / "fake.png").write_text(SECRET)  # a regular file, but not a PNG image
    page = build_report(run)
    encoded = base64.b64encode((SECRET + "\n").encode()).decode()[:24]
    assert SECRET not in page and html.escape(SECRET) not in page
    assert encoded not in page and base64.b64encode(SECRET.encode()).decode()[:24] not in page
    assert "ok.csv" in page
