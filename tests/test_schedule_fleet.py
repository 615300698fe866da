"""A fleet of missions with ``schedule --summary-only`` (issue #26 item 4): only the batch
summary and its totals are written, with the numbers of the full batch."""

import json
from pathlib import Path

import pandas as pd
import pytest

from propsched.cli import main
from propsched.commands.fleet import batch_totals

MISSION = Path(__file__).parents[1] / "missions" / "reference_103.csv"


def _small_missions(folder: Path) -> None:
    """Two 6-step missions cut from the reference mission (climb and cruise parts)."""
    folder.mkdir()
    full = pd.read_csv(MISSION, comment="#")
    for name, first in (("climb6", 2), ("cruise6", 24)):
        part = full[(full.step >= first) & (full.step < first + 6)].copy()
        part["step"] = range(1, 7)
        part.to_csv(folder / f"{name}.csv", index=False)


def test_summary_only_writes_the_totals_of_the_full_batch(tmp_path):
    missions = tmp_path / "missions"
    _small_missions(missions)
    full, fleet = tmp_path / "full", tmp_path / "fleet"
    common = ["--nogo", "none", "--mode", "both", "--no-diagnostics", "--plots", "none"]
    assert main(["schedule", str(missions), *common, "--out", str(full)]) == 0
    assert main(["schedule", str(missions), *common, "--out", str(fleet),
                 "--summary-only"]) == 0
    assert sorted(p.name for p in fleet.iterdir()) == ["batch_summary.csv",
                                                       "batch_totals.json"]
    a, b = pd.read_csv(full / "batch_summary.csv"), pd.read_csv(fleet / "batch_summary.csv")
    for c in ("energy_multi_kWh", "energy_three_kWh", "steps"):
        assert list(b[c]) == list(a[c])  # the same solves, only fewer files
    totals = json.loads((fleet / "batch_totals.json").read_text())
    assert totals["missions"] == 2 and totals["status"] == {"ok": 2}
    assert totals["steps"] == 12
    assert totals["energy_kWh"]["multi"] == pytest.approx(a.energy_multi_kWh.sum(), rel=1e-12)
    assert totals["missions_per_mode"] == {"multi": 2, "three": 2}
    e3 = a.energy_three_kWh.sum()
    assert totals["energy_saving_constrained_percent"] == pytest.approx(
        100 * (1 - a.energy_multi_kWh.sum() / e3), rel=1e-12)


def test_totals_sum_solved_missions_and_weigh_by_energy():
    rows = [{"mission": "a", "status": "ok", "steps": 10, "wall_s": 1.0,
             "energy_multi_kWh": 90.0, "energy_three_kWh": 100.0},
            {"mission": "b", "status": "ok", "steps": 5, "wall_s": 0.5,
             "energy_multi_kWh": 1.0, "energy_three_kWh": 2.0},  # 50 % on a tiny hop
            {"mission": "c", "status": "failed", "error": "unreachable"},
            {"mission": "d", "status": "ok", "steps": 7, "wall_s": 0.25,
             "energy_multi_kWh": 40.0}]  # its 3-speed baseline was infeasible
    t = batch_totals(rows)
    assert t["missions"] == 4 and t["status"] == {"ok": 3, "failed": 1}
    assert t["steps"] == 22 and t["solver_wall_s"] == 1.75
    assert t["energy_kWh"] == {"multi": 131.0, "three": 102.0}
    assert t["missions_per_mode"] == {"multi": 3, "three": 2}
    # over the missions with both modes, 91 vs 102 kWh: 10.78 %, not the mean of 10 % and
    # 50 %, and not 131 vs 102 kWh (d has no baseline to compare with)
    assert t["energy_saving_constrained_percent"] == pytest.approx(100 * (1 - 91 / 102))
    assert t["saving_over_missions"] == 2


def test_summary_only_of_one_mission_writes_no_mission_folder(tmp_path):
    out = tmp_path / "one"
    assert main(["schedule", str(MISSION), "--nogo", "none", "--mode", "multi",
                 "--no-diagnostics", "--out", str(out), "--summary-only"]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["batch_summary.csv", "batch_totals.json"]
    assert "energy_saving_constrained_percent" not in json.loads(
        (out / "batch_totals.json").read_text())  # no baseline solved: no saving to state


def test_bands_found_once_for_the_batch_equal_the_jobs_own(tmp_path):
    # a batch finds the --nogo auto bands once on the client and hands them to every job;
    # the job then solves exactly what it solved finding them itself
    from dataclasses import replace

    from propsched.commands.schedule import ScheduleJob, run_schedule_job
    from propsched.geometry import load_propeller
    from propsched.schedule.branch import load_bands
    from propsched.schedule.limits import limits_for

    missions = tmp_path / "missions"
    _small_missions(missions)
    prop = load_propeller(None)
    limits = limits_for(prop.operating)
    own = ScheduleJob(mission=str(missions / "climb6.csv"), propeller=None, limits=limits,
                      mode="both", nogo="auto", out_dir=None, diagnostics=False, plots=False)
    bands, source = load_bands("auto", prop, None, rpm_range=(limits.rpm_min, limits.rpm_max))
    assert bands  # the bundled propeller has no-go bands in its rpm range
    given = replace(own, bands=tuple(bands), band_source=source)
    a, b = run_schedule_job(own), run_schedule_job(given)
    a.pop("wall_s"), b.pop("wall_s")
    assert a == b and a["status"] == "ok"
