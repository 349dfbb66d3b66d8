"""The README's numbers come from the committed results (issue #49): measurements/readme_tables.py regenerates its
glance and detection tables and the top figure's caption; the README must equal what it generates."""
import sys

from conftest import ROOT

sys.path.insert(0, str(ROOT / "measurements"))
import readme_tables  # noqa: E402


def test_readme_tables_are_generated_from_the_committed_results():
    text = (ROOT / "README.md").read_text()
    assert readme_tables.render(text) == text, "README.md differs: run .venv/bin/python measurements/readme_tables.py --write"


def test_a_changed_result_changes_the_readme(tmp_path, monkeypatch):
    """The test can fail: a detection report with another AUROC gives another README."""
    import json
    import shutil

    det = tmp_path / "detect"
    shutil.copytree(readme_tables.V / "detect", det)
    r = json.loads((det / "detect_gib.json").read_text())
    r["auroc"] = 0.5
    (det / "detect_gib.json").write_text(json.dumps(r))
    real = readme_tables.detect
    monkeypatch.setattr(readme_tables, "detect", lambda p: real(det / p.name if p.parent.name == "detect" else p))
    text = (ROOT / "README.md").read_text()
    assert readme_tables.render(text) != text and "0.500 [" in readme_tables.render(text)


def test_readme_is_under_20_kb():
    assert len((ROOT / "README.md").read_bytes()) < 20_000
