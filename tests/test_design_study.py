"""The design study driver (propsched.design.study, .front, .outputs) and the ``design``
command."""

import json

import numpy as np
import pandas as pd
import pytest

from propsched.cli import main
from propsched.design.checkpoint import ARCHIVE_FIELDS
from propsched.design.front import merged_front, select
from propsched.design.outputs import write_outputs
from propsched.design.plots import all_figures
from propsched.design.problem import DesignProblem
from propsched.design.study import (
    Population,
    archived_evaluation,
    make_algorithm,
    run_study,
)
from propsched.geometry import load_propeller

POP, GEN = 24, 6
VARIABLES = ["x1_polar", "x2_polar", "x3_polar", "x4_polar", "diameter_mm", "blades",
             "hub_ratio", "rpm_toc"]


@pytest.fixture(scope="module")
def small_runs():
    return run_study(["nsga2", "smsemoa"], 1, POP, GEN, seed=3, workers=1, show_progress=False)


def test_small_budget_run_finds_feasible_designs(small_runs):
    for run in small_runs:
        e = run.evaluations
        # every generation evaluates a full population of distinct designs: the initial
        # sampling, then POP offspring that pymoo's mating repeats until none duplicates
        # another or a member of the population (eliminate_duplicates)
        per_generation = e.groupby("generation").size()
        assert per_generation.index.tolist() == list(range(1, GEN + 1))
        assert (per_generation == POP).all() and len(e) == POP * GEN
        assert not e.duplicated(subset=["generation", *VARIABLES]).any()
        assert e["feasible"].sum() > 0
        feas = e[e["feasible"]]
        assert np.all(feas[[f"g_{c}" for c in DesignProblem().constraints]].to_numpy() <= 0)
        assert np.all(np.isfinite(feas[["P_TOC_kW", "P_Toff_kW"]].to_numpy()))


def test_merged_front_is_nondominated(small_runs):
    evals = pd.concat([r.evaluations for r in small_runs], ignore_index=True)
    front = merged_front(evals, DesignProblem())
    F = front[["P_TOC_kW", "P_Toff_kW"]].to_numpy()
    assert len(F) >= 1
    for i in range(len(F)):
        dominated = np.all(F <= F[i], axis=1) & np.any(F < F[i], axis=1)
        assert not dominated.any()
    feas = evals[evals["feasible"]][["P_TOC_kW", "P_Toff_kW"]].to_numpy()
    # every feasible evaluation is weakly dominated by some front member
    for f in feas:
        assert np.any(np.all(F <= f + 1e-9, axis=1))


def test_outputs_and_same_seed_byte_identical(tmp_path, small_runs):
    """Two runs on two workers go at once in threads, their populations on the shared
    workers (whole batches while both run, split in two once one has ended): the outputs are
    byte-identical to the serial runs'."""
    a, b = tmp_path / "a", tmp_path / "b"
    write_outputs(small_runs, a)
    again = run_study(["nsga2", "smsemoa"], 1, POP, GEN, seed=3, workers=2,
                      show_progress=False)
    write_outputs(again, b)
    assert (a / "pareto.csv").read_bytes() == (b / "pareto.csv").read_bytes()
    assert (a / "evaluations.csv").read_bytes() == (b / "evaluations.csv").read_bytes()
    pareto = pd.read_csv(a / "pareto.csv")
    for col in ("airfoil_1", "re_polar_4", "diameter_mm", "blades", "hub_ratio", "rpm_toc",
                "P_TOC_kW", "P_Toff_kW", "rpm_takeoff", "pitch_takeoff_deg"):
        assert col in pareto.columns
    hv = pd.read_csv(a / "hypervolume.csv")
    assert set(hv["algorithm"]) == {"nsga2", "smsemoa"}
    # the archive holds the final population (its rows are taken from the archive)
    assert (hv["hv_final"] >= 0).all() and (hv["hv_archive"] >= hv["hv_final"]).all()
    prop = load_propeller(a / "design.json")
    summary = json.loads((a / "summary.json").read_text())
    sel = pareto.iloc[summary["selected_row"]]
    assert prop.diameter_m == pytest.approx(sel["diameter_mm"] / 1000)
    assert prop.design["P_TOC_kW"] == pytest.approx(sel["P_TOC_kW"], rel=1e-9)


def test_single_run_population_parallel_equals_serial(tmp_path, small_runs):
    """One run on two workers splits every population (and repair batch) over them
    (study.Population): the outputs are byte-identical to the serial run's."""
    serial = [r for r in small_runs if r.algorithm == "nsga2"]
    pooled = run_study(["nsga2"], 1, POP, GEN, seed=3, workers=2, show_progress=False)
    a, b = tmp_path / "a", tmp_path / "b"
    write_outputs(serial, a)
    write_outputs(pooled, b)
    for name in ("evaluations.csv", "pareto.csv"):
        assert (a / name).read_bytes() == (b / name).read_bytes()


def test_outputs_shared_with_forked_children_are_the_same_files(tmp_path, small_runs):
    """write_outputs(workers=3) re-evaluates the front designs and the paper propeller in
    shares (outputs.front_jobs), all but the first in forked children (at least one: a front
    design and the paper propeller make two shares): every file is the same as from one
    process, byte for byte."""
    a, b = tmp_path / "a", tmp_path / "b"
    one = write_outputs(small_runs, a)
    three = write_outputs(small_runs, b, workers=3)
    for name in ("pareto.csv", "evaluations.csv", "hypervolume.csv", "design.json",
                 "summary.json"):
        assert (a / name).read_bytes() == (b / name).read_bytes(), name
    for name in ARCHIVE_FIELDS:
        assert np.array_equal(getattr(one.paper_evaluation, name),
                              getattr(three.paper_evaluation, name), equal_nan=True), name


def test_population_blocks_split_a_batch_over_idle_workers():
    """Population cuts a batch into ceil(workers / runs) contiguous blocks, none empty."""
    run = Population(None, DesignProblem(), workers=2)
    sizes = {n: [len(b) for b in run._split(np.zeros((n, 8)))] for n in (1, 2, 3, 100)}
    assert sizes == {1: [1], 2: [1, 1], 3: [2, 1], 100: [50, 50]}
    many = Population(None, DesignProblem(), workers=4)
    assert [len(b) for b in many._split(np.zeros((5, 8)))] == [2, 1, 1, 1]


def test_a_design_alone_evaluates_as_in_a_batch():
    """Every field of a design's evaluation is the same to the bit alone as in a batch (and
    so wherever a batch is cut into blocks or over workers). The station mixes are summed
    per design: a BLAS product rounds a one-design batch (a matrix-vector kernel) otherwise
    than a larger one, which moved powers by up to 1.6e-5 W and constraints by 4e-9."""
    problem = DesignProblem()
    rng = np.random.default_rng(0)
    X = problem.snap_reynolds(problem.on_grid(
        np.array([rng.integers(problem.xl, problem.xu + 1) for _ in range(12)])))
    batch = problem.evaluate_batch(X)
    names = [k for k, v in vars(batch).items()
             if isinstance(v, np.ndarray) and v.shape[:1] == (len(X),)]
    assert {"objectives", "G", "chord", "twist", "point_power"} <= set(names)
    for i in (3, 8, 10):  # designs whose powers moved alone before the per-design sums
        alone = problem.evaluate_batch(X[i:i + 1])
        for name in names:
            np.testing.assert_array_equal(getattr(alone, name)[0], getattr(batch, name)[i],
                                          err_msg=name)
    assert [(s.start, s.stop) for s in problem.design_blocks(7, 3)] == [(0, 3), (3, 6),
                                                                          (6, 7)]


def test_a_design_repaired_alone_evaluates_as_in_a_batch():
    """The Reynolds repair keeps each design's MIL result for the evaluation; a repair pass
    of one design (a batch whose other designs the last pass left unchanged, or a block of
    it on a worker) designed it alone, which rounded otherwise before the per-design station
    mixes (geometry.per_design), so `design --workers 2` on data/aircraft/hialt.toml (pop 40,
    gen 16) wrote its generation-8 design 319 with beta75_cruise_deg 42.98815433 against
    42.98815432 on one worker (5.0e-11 rad). Two designs of that study, repaired one at a
    time, evaluate as repaired together."""
    from pathlib import Path

    from propsched.commands.design import read_requirements

    req, _ = read_requirements(Path(__file__).parent / "data" / "aircraft" / "hialt.toml")
    X = np.array([[8344, 13891, 3442, 8137, 2800, 4, 195, 1469],
                  [8766, 14346, 13003, 15824, 2790, 4, 196, 1452]])
    together = DesignProblem(req)
    together.snap_reynolds(X)
    alone = DesignProblem(req)
    for k in range(len(X)):
        alone.snap_reynolds(X[[k]])
    a, b = together.evaluate_batch(X), alone.evaluate_batch(X)
    for name in ARCHIVE_FIELDS:
        assert np.array_equal(getattr(a, name), getattr(b, name), equal_nan=True), name


def test_final_population_from_the_archive_equals_its_evaluation():
    """archived_evaluation takes a population's rows from the archive: each equals a fresh
    evaluation of the design in another batch, exactly (a design's evaluation depends on that
    design only, which is also what makes the population-parallel runs equal the serial)."""
    problem = DesignProblem()
    rng = np.random.default_rng(7)
    records = [problem.evaluate_batch(rng.integers(problem.xl, problem.xu + 1, size=(30, 8)))
               for _ in range(2)]
    X = np.concatenate([records[1].X[[4, 0, 17]], records[0].X[[29, 3]]]).astype(float)
    taken, fresh = archived_evaluation(records, X), problem.evaluate_batch(X)
    assert taken.feasible.tolist() == fresh.feasible.tolist()
    for name in ARCHIVE_FIELDS:
        assert np.array_equal(getattr(taken, name), getattr(fresh, name), equal_nan=True), name
    with pytest.raises(RuntimeError, match="missing from the run's archive"):
        archived_evaluation(records, X + 1000)


def test_a_failing_run_stops_the_runs_beside_it():
    """Runs at once in threads (two runs, two workers): the first failure is raised and the
    other run ends at its next generation instead of running to the end."""
    seen = []

    def hook(algorithm, seed, generation):
        seen.append((algorithm, generation))
        if algorithm == "nsga2" and generation == 1:
            raise RuntimeError("boom")

    with pytest.raises(RuntimeError, match="boom"):
        run_study(["nsga2", "smsemoa"], 1, POP, GEN, seed=3, workers=2, show_progress=False,
                  on_generation=hook)
    assert 0 < sum(a == "smsemoa" for a, _ in seen) < GEN


def test_agemoea_compiled_functions_are_disk_cached(monkeypatch):
    """Configured as the commands layer configures the process (``runtime.configure``: numba
    caching on; the C-library calls are not needed here), the AGE-MOEA algorithm keeps its
    numba functions in the on-disk cache. (Unconfigured, the library leaves pymoo alone:
    tests/test_runtime.py; this test passed before only if another test had configured the
    process.)"""
    from numba.core.caching import NullCache
    from pymoo.algorithms.moo import age

    from propsched import runtime

    monkeypatch.setattr(runtime, "_settings", runtime.Settings(
        share_malloc_arena=False, trim_before_solve=False, numba_cache=True))
    make_algorithm("agemoea", 8)
    for fn in (age.find_corner_solutions, age.point_2_line_distance,
               age.AGEMOEASurvival.minkowski_distances):
        assert not isinstance(fn._cache, NullCache)


def test_figures_on_workers_equal_serial(tmp_path, small_runs):
    """The figure jobs drawn on two local processes give the same files byte for byte."""
    a, b = tmp_path / "a", tmp_path / "b"
    for folder, workers in ((a, 1), (b, 2)):
        all_figures(folder, write_outputs(small_runs, folder), workers=workers)
    names = sorted(p.name for p in a.iterdir() if p.suffix in (".png", ".csv"))
    assert "exploration.csv" in names and len([n for n in names if n.endswith(".png")]) == 8
    for name in names:
        assert (a / name).read_bytes() == (b / name).read_bytes(), name


def test_selection_rules():
    front = pd.DataFrame({"P_TOC_kW": [400.0, 450.0, 500.0], "P_Toff_kW": [1000.0, 900.0,
                                                                         880.0]})
    obj = ["P_TOC_kW", "P_Toff_kW"]
    assert select(front, None, obj)[0] == 1
    assert select(front, "1,0", obj)[0] == 0
    assert select(front, "0,1", obj)[0] == 2
    assert select(front, "2", obj)[0] == 2


def test_a_mission_objective_picks_the_lowest_mission_energy():
    """With a mission objective the default pick is the front's lowest mission energy, not
    the nearest-ideal compromise (issue 21: that one flew the mission 0.8 % worse); weights
    still choose the compromise."""
    front = pd.DataFrame({"P_TOC_kW": [400.0, 450.0, 500.0, 520.0],
                          "P_Toff_kW": [1000.0, 900.0, 880.0, 870.0],
                          "E_ref_kWh": [690.0, 680.0, 682.0, 679.5]})
    obj = ["P_TOC_kW", "P_Toff_kW", "E_ref_kWh"]
    row, rule = select(front, None, obj)
    assert row == 3 and "lowest mission energy E_ref_kWh" in rule
    assert select(front, "1,1,1", obj)[0] == 1  # nearest the ideal point


@pytest.mark.parametrize("argv, text", [
    (["--algorithms", "armoea"], "unknown algorithm"),
    (["--pop", "2"], "--pop must be at least"),
    (["--pick", "1,2,3"], "--pick weights"),
    (["--pick", "x,1"], "--pick weights"),
])
def test_cli_errors_are_one_line(tmp_path, capsys, argv, text):
    code = main(["design", "--out", str(tmp_path / "o"), *argv])
    err = capsys.readouterr().err.strip()
    assert code == 2 and text in err and "\n" not in err


def test_cli_small_study(tmp_path, capsys):
    out = tmp_path / "study"
    code = main(["design", "--algorithms", "nsga2", "--seeds", "1", "--pop", "16", "--gen",
                 "4", "--seed", "1", "--out", str(out)])
    assert code == 0
    for name in ("pareto.csv", "evaluations.csv", "hypervolume.csv", "design.json",
                 "summary.json", "exploration.csv", "fig05_ptoc_diameter_blades.png",
                 "fig06_ptoff_diameter_blades.png", "fig07_ptoc_diameter_hub.png",
                 "fig08_ptoff_diameter_hub.png", "fig09_pareto.png", "fig10_twist.png",
                 "fig11_chord.png", "fig12_blade.png"):
        assert (out / name).exists(), name
    assert "designs on the merged front" in capsys.readouterr().out
    # the transition setting of the study's polars travels with the propeller (the default)
    assert json.loads((out / "design.json").read_text())["polars"] == {"ncrit": 6.0}


@pytest.mark.parametrize("pick", ["abc", "9999", "-1", "1.5"])
def test_bad_pick_is_rejected_before_the_study(tmp_path, capsys, pick):
    """--pick is checked before any work: nothing is written (no checkpoints either)."""
    out = tmp_path / "o"
    code = main(["design", "--algorithms", "nsga2", "--seeds", "1", "--pop", "4", "--gen", "1",
                 "--pick", pick, "--out", str(out)])
    err = capsys.readouterr().err.strip()
    assert code == 2 and "--pick" in err and "\n" not in err
    assert not out.exists()


def test_no_feasible_design_writes_no_result_file(tmp_path, capsys, monkeypatch):
    """An empty merged front stops before pareto.csv/evaluations.csv/hypervolume.csv, and
    the --out folder the run created is removed with its checkpoints."""
    import propsched.design.outputs as outputs

    monkeypatch.setattr(outputs, "merged_front", lambda evals, *a, **k: evals.iloc[:0])
    out = tmp_path / "o"
    code = main(["design", "--algorithms", "nsga2", "--seeds", "1", "--pop", "4", "--gen", "1",
                 "--out", str(out)])
    err = capsys.readouterr().err.strip().splitlines()[-1]  # after the progress bar
    assert code == 2 and err.startswith("propsched: error: no feasible design")
    # a user error leaves nothing behind, not even the checkpoints (issue 25, item 9)
    assert not out.exists()
