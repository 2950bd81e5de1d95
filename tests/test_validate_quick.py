"""`capsule validate --quick` (what CI runs): every check passes and the report files exist."""
import json

from comparisons.cli import main as capsule


def test_validate_quick(tmp_path, capsys):
    rc = capsule(["validate", "--quick", "--out", str(tmp_path)])
    out = capsys.readouterr().out
    print(out)
    summary = json.loads((tmp_path / "summary.json").read_text())
    names = [c["name"] for c in summary["checks"]]
    assert any("Taylor" in n for n in names) and any("Ca → 0" in n for n in names)
    failed = [c["name"] for c in summary["checks"] if not c["passed"]]
    assert rc == 0 and summary["passed"], failed
    assert "| check | value | reference | tolerance | pass |" in (tmp_path / "report.md").read_text()
