"""The study pages' numbers are their studies' data: every data block of the documentation (a
stretch of a page between ``<!-- data: STUDY WHICH -->`` and ``<!-- /data -->``) is what
scenarios/STUDY.py's ``table(res, WHICH)`` makes from the JSON committed in outputs/reference/.
A study rerun and its JSON copied there makes its pages fail here until ``python
scenarios/study_pages.py --write`` has rewritten them, so a number in a block cannot drift from
the run that measured it. Each page also shows what made the JSON of each study it holds (a
provenance block, generated from the JSON's "provenance" key)."""
import datetime as dt
import json
import re
import sys
from pathlib import Path

from conftest import forge_a_block_digit

ROOT = Path(__file__).resolve().parents[1]


def _blocks(study):
    sp = study("study_pages")
    return [(page.relative_to(ROOT).as_posix(), name, which) for page in sp.pages()
            for name, which, _ in sp.blocks(page)]


def test_the_study_pages_hold_their_numbers_in_data_blocks(study):
    """The studies whose data is committed each have a block on their pages."""
    found = {(name, which) for _, name, which in _blocks(study)}
    for name, which in (("material_laws", "uniaxial"), ("material_laws", "von_mises"),
                        ("fracture_rules", "small"), ("fracture_rules", "von_karman"),
                        # the readings in prose (tests/test_page_numbers.py: no number typed there)
                        ("material_laws", "findings"), ("material_laws", "von_mises_findings"),
                        ("fracture_rules", "findings"), ("fracture_rules", "search_161"),
                        ("fracture_length", "convergence"), ("fracture_length", "findings"),
                        ("fracture_length", "lengths"), ("fracture_length_cost", "cost"),
                        ("large_deflection_study", "ball_energy"), ("large_deflection_study", "grid_study"),
                        ("section_loops", "plastic_work"), ("impact_convergence", "findings"),
                        ("ballistic_limit", "findings"), ("ballistic_studies", "grid_findings"),
                        ("ballistic_studies", "conclusion"), ("ballistic_studies", "finer_grids"),
                        ("membrane_rate", "findings"), ("membrane_cost", "findings"), ("material_cost", "noise"),
                        ("material_cost", "same_speed"), ("material_cost", "quiet")):
        assert (name, which) in found, (name, which)
    sp = study("study_pages")
    for _, name, which in _blocks(study):
        assert all(f.is_file() for f in sp.data_files(name, which)), (name, which)


def test_every_data_block_is_its_json(study):
    sp = study("study_pages")
    bad = sp.stale()
    assert not bad, "\n".join(f"{p.relative_to(ROOT)}: block {n} {w} should read:\n{want}" for p, n, w, want in bad)


def test_a_block_that_differs_from_its_json_is_found(study, tmp_path, monkeypatch):
    """The check itself can fail: a page whose block has one digit changed is reported."""
    sp = study("study_pages")
    _, _, block = forge_a_block_digit(sp, tmp_path, monkeypatch)
    bad = sp.stale()
    assert [(b[1], b[2]) for b in bad] == [block]


def test_every_study_on_a_page_shows_what_made_its_data(study):
    """Each page that holds a study's blocks also holds that study's provenance block, and it names
    every JSON file the study's blocks read."""
    sp = study("study_pages")
    for page in sp.pages():
        found = sp.blocks(page)
        studies = {name for name, which, _ in found if which != sp.PROVENANCE}
        shown = {name: body for name, which, body in found if which == sp.PROVENANCE}
        assert set(shown) == studies, (page, studies ^ set(shown))
        for name, body in shown.items():
            read = {f for n, which, _ in found if n == name and which != sp.PROVENANCE for f in sp.data_files(n, which)}
            named = set(re.findall(r"^- `([^`]+)`: ", body, flags=re.M))
            assert {f.relative_to(ROOT).as_posix() for f in read} <= named, (page, name)


LINE = re.compile(r"^- `(?P<path>[^`]+)`: (?:made with taichi_dem (?P<version>\S+) \(Taichi (?P<taichi>\S+)\) at "
                  r"commit (?P<commit>\S+) on (?P<date>\d{4}-\d\d-\d\d)|(?P<before>made before provenance was "
                  r"recorded)|(?P<quick>the script's result stored for tests/test_study_mains.py))", re.M)


def _lines_match_their_json(body):
    lines = list(LINE.finditer(body))
    assert lines and len(lines) == body.count("\n- "), body
    for m in lines:
        data = json.loads((ROOT / m["path"]).read_text(encoding="utf-8"))
        p = data.get("provenance")
        if p is None:   # a quick result is stored without it (tests/test_study_mains.py's _untimed)
            assert m["quick"] if m["path"].startswith("outputs/reference/quick/") else m["before"], m.group()
        else:
            assert (m["version"], m["taichi"], m["commit"]) == (p["version"], p["taichi"], p["commit"]), m.group()
            assert dt.datetime.fromisoformat(p["date"]).date().isoformat() == m["date"], m.group()
    return lines


def test_the_provenance_lines_say_what_their_json_says(study, tmp_path, monkeypatch):
    """Each line of a provenance block reads its JSON's "provenance" (version, Taichi, commit, the
    date), or says the JSON was made before provenance was recorded where it has none; a study rerun
    now (a JSON with provenance) gets its commit, version and date on the page."""
    sp = study("study_pages")
    for page in sp.pages():
        for name, which, body in sp.blocks(page):
            if which == sp.PROVENANCE:
                _lines_match_their_json(body)
    # a JSON with provenance (as every study now writes it) next to one without
    from taichi_dem.io.export import provenance

    ref = tmp_path / "outputs" / "reference"
    ref.mkdir(parents=True)
    made = provenance(ROOT)
    (ref / "membrane_rate.json").write_text(json.dumps({"rows": [], "provenance": made}))
    (ref / "membrane_rate_before.json").write_text(json.dumps({"rows": []}))
    (ref / "membrane_rate_sections.json").write_text(json.dumps({"rows": [], "provenance": made}))
    monkeypatch.setattr(sp, "REFERENCE", ref)
    body = sp.expected("membrane_rate", sp.PROVENANCE)
    assert f"taichi_dem {made['version']} (Taichi {made['taichi']}) at commit {made['commit']} on " \
           f"{made['date'][:10]}" in body
    assert "membrane_rate_before.json`: made before provenance was recorded" in body
    monkeypatch.setattr(sys.modules[__name__], "ROOT", tmp_path)
    assert [bool(m["before"]) for m in _lines_match_their_json(body)] == [False, True, False]
