"""Design studies on a Dask cluster and resumable studies: a Dask
LocalCluster of 2 workers and interrupted-then-resumed studies give byte-identical
pareto.csv and evaluations.csv to the serial, uninterrupted run."""

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from propsched.cli import main
from propsched.design import checkpoint as ckpt
from propsched.design.outputs import write_outputs
from propsched.design.study import RunJob, run_job, run_study
from propsched.errors import UserError

ALGS, SEEDS, POP, GEN, SEED = ("nsga2", "agemoea", "smsemoa"), 1, 12, 5, 11


def outputs(runs, folder):
    write_outputs(runs, folder)
    return {name: (folder / name).read_bytes() for name in ("pareto.csv", "evaluations.csv")}


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The uninterrupted serial study without checkpoints."""
    runs = run_study(ALGS, SEEDS, POP, GEN, SEED, show_progress=False)
    return outputs(runs, tmp_path_factory.mktemp("reference"))


def interrupt_at(algorithm, generation):
    def hook(alg, seed, gen):
        if alg == algorithm and gen == generation:
            raise KeyboardInterrupt  # what Ctrl-C or a kill does: the process stops here
    return hook


@pytest.mark.parametrize("stops", [
    [("nsga2", 1)],                       # first run, after its first generation
    [("agemoea", 2), ("smsemoa", 4)],     # one run done, one half; then killed again
])
def test_interrupted_study_resumes_to_the_same_outputs(tmp_path, reference, stops):
    folder = tmp_path / "checkpoints"
    for k, (alg, gen) in enumerate(stops):
        with pytest.raises(KeyboardInterrupt):
            run_study(ALGS, SEEDS, POP, GEN, SEED, show_progress=False,
                      checkpoint_dir=folder, resume=k > 0, on_generation=interrupt_at(alg, gen))
        state = ckpt.RunCheckpoint(folder, alg, SEED, "unused").folder / ckpt.STATE_FILE
        with np.load(state, allow_pickle=False) as data:
            assert int(data["generation"]) == gen
    runs = run_study(ALGS, SEEDS, POP, GEN, SEED, show_progress=False, checkpoint_dir=folder,
                     resume=True)
    last_alg, last_gen = stops[-1]
    assert {r.algorithm: r.resumed_from for r in runs}[last_alg] == last_gen
    assert outputs(runs, tmp_path / "out") == reference
    # every checkpoint file is plain numbers and text (no pickled objects)
    for path in folder.rglob("*.npz"):
        with np.load(path, allow_pickle=False) as data:
            assert all(data[k].dtype.kind in "biufU" for k in data.files), path


def test_resuming_a_finished_study_recomputes_nothing(tmp_path, reference):
    folder = tmp_path / "checkpoints"
    first = run_study(ALGS, SEEDS, POP, GEN, SEED, show_progress=False, checkpoint_dir=folder)
    assert outputs(first, tmp_path / "a") == reference

    def no_generation(*_):
        raise AssertionError("a finished run ran another generation")

    again = run_study(ALGS, SEEDS, POP, GEN, SEED, show_progress=False, checkpoint_dir=folder,
                      resume=True, on_generation=no_generation)
    assert [r.resumed_from for r in again] == [GEN] * len(ALGS)
    assert outputs(again, tmp_path / "b") == reference


def test_dask_local_cluster_equals_serial(tmp_path):
    """2 Dask workers on loopback (propsched.parallel.engine("local", 2)), checkpointing."""
    algs, seeds, pop, gen, seed = ("nsga2", "smsemoa"), 2, 12, 3, 3
    serial = outputs(run_study(algs, seeds, pop, gen, seed, show_progress=False),
                     tmp_path / "serial")
    runs = run_study(algs, seeds, pop, gen, seed, show_progress=False, scheduler="local",
                     workers=2, checkpoint_dir=tmp_path / "dask" / "checkpoints")
    assert [(r.algorithm, r.seed) for r in runs] == [(a, seed + k) for a in algs
                                                      for k in range(seeds)]
    assert all(r.checkpointed for r in runs)
    assert outputs(runs, tmp_path / "dask") == serial


def test_killed_cli_study_resumes_with_the_same_front(tmp_path):
    """A real kill (SIGKILL) of ``python -m propsched design``, then ``design --resume``
    with only --out: the settings come from the checkpoint, the outputs are identical."""
    algs, seeds, pop, gen, seed = ("nsga2",), 2, 12, 8, 5
    ref = outputs(run_study(algs, seeds, pop, gen, seed, show_progress=False),
                  tmp_path / "reference")
    out = tmp_path / "study"
    first = out / ckpt.FOLDER / ckpt.run_name("nsga2", seed) / ckpt.STATE_FILE
    proc = subprocess.Popen(
        [sys.executable, "-m", "propsched", "design", "--algorithms", "nsga2", "--seeds",
         str(seeds), "--pop", str(pop), "--gen", str(gen), "--seed", str(seed), "--out",
         str(out)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
        env={**os.environ, "PYTHONUNBUFFERED": "1"})
    try:
        deadline = time.monotonic() + 60
        while ckpt.read_progress(first.parent.parent, first.parent.name) < 2:
            assert proc.poll() is None, "the study ended before it could be killed"
            assert time.monotonic() < deadline
            time.sleep(0.02)
        proc.send_signal(signal.SIGKILL)
    finally:
        proc.wait()
    assert not (out / "pareto.csv").exists()  # it was killed mid-study
    assert main(["design", "--resume", "--out", str(out)]) == 0
    assert {k: (out / k).read_bytes() for k in ref} == ref
    summary = json.loads((out / "summary.json").read_text())
    assert summary["options"]["resume"] is True and summary["options"]["pop"] == pop


@pytest.fixture(scope="module")
def small_checkpointed(tmp_path_factory):
    out = tmp_path_factory.mktemp("small")
    run_study(["nsga2"], 1, 8, 2, 0, show_progress=False, checkpoint_dir=out / ckpt.FOLDER)
    return out


@pytest.mark.parametrize("argv, text", [
    (["--pop", "16"], "--pop 8, not --pop 16"),
    (["--gen", "3", "--seed", "1"], "--gen 2 --seed 0, not --gen 3 --seed 1"),
    (["--algorithms", "nsga2,smsemoa"], "--algorithms nsga2, not --algorithms nsga2,smsemoa"),
])
def test_resume_with_other_settings_is_a_one_line_error(small_checkpointed, capsys, argv,
                                                        text):
    code = main(["design", "--resume", "--out", str(small_checkpointed), *argv])
    err = capsys.readouterr().err.strip()
    assert code == 2 and text in err and "\n" not in err
    assert "without --resume" in err


def test_resume_without_checkpoints_is_a_one_line_error(tmp_path, capsys):
    assert main(["design", "--resume", "--out", str(tmp_path / "empty")]) == 2
    err = capsys.readouterr().err.strip()
    assert "no checkpoints" in err and "\n" not in err


def test_foreign_or_altered_checkpoints_are_refused(tmp_path):
    folder = tmp_path / ckpt.FOLDER
    run_study(["nsga2"], 1, 8, 2, 0, show_progress=False, checkpoint_dir=folder)
    state = folder / ckpt.run_name("nsga2", 0) / ckpt.STATE_FILE
    with np.load(state, allow_pickle=False) as data:
        arrays = {k: data[k] for k in data.files}
    arrays["settings_sha256"] = np.array("0" * 64)  # e.g. a file from another study
    with open(state, "wb") as f:
        np.savez(f, **arrays)
    with pytest.raises(UserError, match="not written by this study"):
        run_study(["nsga2"], 1, 8, 2, 0, show_progress=False, checkpoint_dir=folder,
                  resume=True)
    study = json.loads((folder / ckpt.STUDY_FILE).read_text())
    (folder / ckpt.STUDY_FILE).write_text(json.dumps({**study, "format": "other/1"}))
    with pytest.raises(UserError, match=f"not a {ckpt.FORMAT} file"):
        run_study(["nsga2"], 1, 8, 2, 0, show_progress=False, checkpoint_dir=folder,
                  resume=True)
    # a fresh study does not delete a checkpoints folder that is not ours
    with pytest.raises(UserError, match="not a propsched checkpoint folder"):
        run_study(["nsga2"], 1, 8, 2, 0, show_progress=False, checkpoint_dir=folder)
    assert state.exists()


def test_a_worker_that_does_not_see_the_folder_runs_without_checkpoints(tmp_path):
    nowhere = tmp_path / "not-shared"
    job = RunJob("nsga2", 0, 8, 1, checkpoint_dir=str(nowhere), settings_sha256="x" * 64)
    result = run_job(job)
    assert not result.checkpointed and len(result.evaluations) > 0
    assert not nowhere.exists()


AIRCRAFT = Path(__file__).parent / "data" / "aircraft" / "hialt.toml"


def test_resume_of_a_requirements_study_needs_only_out(tmp_path, capsys, monkeypatch):
    """``design --requirements FILE`` records FILE with its checkpoints, so ``design
    --resume --out OUT`` (what an interrupted study prints) continues it; it used to refuse
    with a requirements hash (the empty text's, e3b0c442...) instead. FILE given relative
    and read back by its absolute path is the same study (the hash is of the values, not of
    the path's spelling; the outputs record the path as first given while it names the
    same file). When FILE is gone the error names --requirements."""
    monkeypatch.chdir(tmp_path)
    req = tmp_path / "aircraft.toml"
    shutil.copy(AIRCRAFT, req)
    out = tmp_path / "study"
    argv = ["design", "--requirements", "aircraft.toml", "--algorithms", "nsga2", "--seeds",
            "1", "--pop", "8", "--gen", "2", "--plots", "none", "--out", "study"]
    assert main(argv) == 0
    first = {k: (out / k).read_bytes() for k in ("pareto.csv", "evaluations.csv",
                                                 "design.json")}
    capsys.readouterr()
    assert main(["design", "--resume", "--plots", "none", "--out", "study"]) == 0
    assert {k: (out / k).read_bytes() for k in first} == first  # the path as it was given
    (tmp_path / "elsewhere").mkdir()
    monkeypatch.chdir(tmp_path / "elsewhere")  # where aircraft.toml names nothing
    assert main(["design", "--resume", "--plots", "none", "--out", str(out)]) == 0
    assert (out / "pareto.csv").read_bytes() == first["pareto.csv"]
    capsys.readouterr()
    req.rename(tmp_path / "moved.toml")
    assert main(["design", "--resume", "--plots", "none", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert "which is gone" in err and "--requirements FILE" in err and "\n" not in err


def test_an_interrupted_study_prints_a_resume_command_that_works(tmp_path, capsys,
                                                                  monkeypatch):
    """The line printed on Ctrl-C repeats the physics options the study was given (the
    checkpoints refuse a resume without them: their hash is a setting)."""
    import propsched.commands.design as design_command

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(design_command, "run_design", interrupted)
    out = tmp_path / "a study"
    assert main(["design", "--requirements", str(AIRCRAFT), "--compressibility", "off",
                 "--reynolds", "station", "--out", str(out)]) == 130
    err = capsys.readouterr().err
    assert (f"continue with: python -m propsched design --resume --compressibility off "
            f"--reynolds station --out '{out}'") in err


def test_resume_with_other_requirements_names_them(small_checkpointed, capsys):
    """A paper-requirements study resumed with a requirements file: the error says which
    requirements each is (it printed --requirements_sha256 and two hashes)."""
    code = main(["design", "--resume", "--requirements", str(AIRCRAFT), "--out",
                 str(small_checkpointed)])
    err = capsys.readouterr().err.strip()
    assert code == 2 and "\n" not in err
    assert "with requirements of the paper, not requirements of sha256 " in err


def test_the_same_requirements_by_another_path_resume_the_study(tmp_path, monkeypatch):
    """--resume with the requirements file named by another path (absolute where the study
    was started with a relative one, or from another folder) was refused: 'the checkpoints
    ... belong to a study with --requirements_sha256 0b1f..., not bd5f...' (the hash took in
    the path the file was read from)."""
    from pathlib import Path

    from propsched.design.requirements import load_requirements

    repo = Path(__file__).resolve().parents[1]
    monkeypatch.chdir(repo)
    relative = load_requirements("aircraft/velis_class.toml")
    absolute = load_requirements(repo / "aircraft" / "velis_class.toml")
    assert relative.source != absolute.source
    settings = [ckpt.study_settings(["nsga2"], 1, 8, 2, 0, requirements=r)
                for r in (relative, absolute)]
    assert settings[0] == settings[1]
    other = load_requirements(repo / "aircraft" / "atr72_class.toml")  # other values: differ
    assert (ckpt.study_settings(["nsga2"], 1, 8, 2, 0, requirements=other)
            ["requirements_sha256"] != settings[0]["requirements_sha256"])


def test_a_checkpoint_overwritten_with_text_is_not_advised_to_unpickle(tmp_path):
    """A state.npz replaced by text (a hand edit, a bad copy) quoted numpy's 'This file
    contains pickled (object) data. If you trust the file you can load it unsafely using the
    allow_pickle= keyword argument'."""
    folder = tmp_path / ckpt.FOLDER
    run_study(["nsga2"], 1, 8, 2, 0, show_progress=False, checkpoint_dir=folder)
    (folder / ckpt.run_name("nsga2", 0) / ckpt.STATE_FILE).write_text("hello\n")
    with pytest.raises(UserError) as exc:
        run_study(["nsga2"], 1, 8, 2, 0, show_progress=False, checkpoint_dir=folder,
                  resume=True)
    assert "(not an .npz archive); delete" in str(exc.value)
    assert "trust" not in str(exc.value) and "allow_pickle" not in str(exc.value)
