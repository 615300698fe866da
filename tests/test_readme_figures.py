"""README.md's figures against the commands it shows (scripts/check_readme_figures.py)."""

import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_readme_database_and_table4_figures_come_from_their_commands(capsys):
    """The seconds-long checks of the script (`--quick`: the database line and the Table 4
    analysis; about 10 s): each README figure within one unit of its last printed digit of
    what the command prints. The main job and the design -> campbell -> schedule chain take
    minutes: run `python scripts/check_readme_figures.py` for those."""
    sys.path.insert(0, str(ROOT / "scripts"))
    try:
        import check_readme_figures
    finally:
        sys.path.remove(str(ROOT / "scripts"))
    assert check_readme_figures.main(["--quick"]) == 0, capsys.readouterr().out
