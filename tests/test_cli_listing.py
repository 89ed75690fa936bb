"""taichi-dem list shows the studies and the study scripts too; the sweep command explains
--executor and refuses --runs without --scatter."""
from pathlib import Path

import pytest

from taichi_dem import ballistic, cli

ROOT = Path(__file__).resolve().parents[1]


def test_list_shows_the_studies_and_every_study_script(capsys, monkeypatch):
    monkeypatch.chdir(ROOT)
    assert cli.main(["list"]) == 0
    out = capsys.readouterr().out
    assert "studies (taichi-dem sweep STUDY" in out and "\n  ballistic-limit " in out
    assert "study scripts (python scenarios/NAME.py" in out
    scripts = sorted(p.stem for p in (ROOT / "scenarios").glob("*.py"))
    from taichi_dem.studies.scenes import SCENES

    for name in scripts:
        if name not in SCENES:                  # the scenes' thin wrappers are listed as scenes
            line = next(ln for ln in out.splitlines() if ln.startswith(f"  {name} "))
            assert len(line.split()) > 3, line    # with its description
    assert "  stability_map " in out and "Stability map of the explicit scheme" in out


def test_list_without_the_repository_says_where_the_scripts_are(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert "stability_map" in cli.scenario_scripts(ROOT / "scenarios")[0]
    scripts, folder = cli.scenario_scripts(tmp_path)                            # an empty folder: none
    assert scripts == {} and folder == tmp_path
    monkeypatch.setattr(cli, "scenario_scripts", lambda folder=None: ({}, None))
    assert cli.main(["list"]) == 0
    assert "study scripts: in the scenarios/ folder of the repository" in capsys.readouterr().out


def test_the_sweep_explains_executor_and_refuses_runs_without_scatter(capsys):
    help_text = " ".join(ballistic.parser().format_help().split())
    assert "--executor {local,dask}" in help_text and "one task per batch on a Dask cluster" in help_text
    assert cli.main(["sweep", "ballistic-limit", "--runs", "10", "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "--runs needs --scatter (identical inputs give identical runs)" in err


@pytest.mark.parametrize("scene", ["ball_impact", "plate_step", "cantilever_step", "ballistic_limit"])
def test_every_scene_takes_reference_and_says_what_it_does(scene, capsys):
    assert cli.main(["run", scene, "--help"]) == 0
    out = " ".join(capsys.readouterr().out.split())
    assert "--reference" in out and "outputs/reference/" in out and "without it nothing there is touched" in out
