"""`polars list` and `polars show` on the shipped database."""

from propsched.cli import main


def test_polars_list_filters_by_text(capsys):
    assert main(["polars", "list", "--match", "naca653218"]) == 0
    out = capsys.readouterr().out
    assert "naca653218" in out and "NACA 65(3)-218" in out
    assert main(["polars", "list", "--match", "no-such-airfoil-xyz"]) == 2


def test_polars_show_prints_every_re_and_plots(tmp_path, capsys):
    png = tmp_path / "m5.png"
    assert main(["polars", "show", "m5", "--plot", str(png)]) == 0
    out = capsys.readouterr().out
    for re_text in ("5e+04", "1e+05", "1e+06", "5e+06"):
        assert re_text in out
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_polars_show_unknown_airfoil_suggests_names(capsys):
    assert main(["polars", "show", "naca65321"]) == 2
    err = capsys.readouterr().err
    assert "unknown airfoil" in err and "did you mean" in err


def test_polars_list_names_the_transition_setting_and_how_to_build_another(capsys):
    """Both bundled transition settings are browsable; an unbundled one is a user error that
    names the bundled ones and the build command."""
    assert main(["polars", "list", "--match", "naca4412"]) == 0
    out = capsys.readouterr().out
    assert "polars_ncrit6.npz (Ncrit 6," in out and "--ncrit 6 (default) or 9" in out
    assert main(["polars", "list", "--match", "naca4412", "--ncrit", "9"]) == 0
    assert "polars_ncrit9.npz (Ncrit 9," in capsys.readouterr().out
    assert main(["polars", "list", "--ncrit", "5"]) == 2
    err = capsys.readouterr().err
    assert "no bundled polar database for Ncrit 5" in err and "Ncrit 6 and 9" in err
    assert "scripts/build_polars.py --ncrit 5" in err


def test_polars_show_plot_to_a_folder_is_one_line_naming_it(tmp_path, capsys):
    """--plot naming a folder failed on the temporary file beside it: 'error:
    /tmp/.x.propsched-...tmp: Is a directory' named no file of the user's."""
    assert main(["polars", "show", "m5", "--plot", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err == (f"propsched: error: --plot: {tmp_path} is a folder; give a file name "
                   f"(e.g. {tmp_path / 'm5.png'})\n")
    assert list(tmp_path.iterdir()) == [] and not list(tmp_path.parent.glob(".*.tmp"))
