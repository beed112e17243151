"""Every number the README and docs/ quote is what the code computes today (docs/quoted_numbers.py; `make
docs` rewrites them), and the rolling table in docs/rolling.md is docs/rolling_table.py's output."""

import runpy
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def _module(name):
    return runpy.run_path(str(ROOT / "docs" / name), run_name="docs")


def test_every_quoted_number_holds():
    assert _module("quoted_numbers.py")["stale"]() == []


def test_the_quote_finder_sees_a_stale_number(tmp_path, monkeypatch):
    """The check can fail: the README with one number changed is reported, naming the old and new text."""
    quoted = _module("quoted_numbers.py")
    readme = (ROOT / "README.md").read_text()
    path, pattern, text = next(q for q in quoted["texts"]() if q[0] == "README.md")
    stale = text.replace(text.split()[1], "999", 1)
    assert stale != text and text in readme
    (tmp_path / "README.md").write_text(readme.replace(text, stale))
    for name in ("docs/ros.md", "docs/model.md", "docs/cli.md"):
        (tmp_path / name).parent.mkdir(exist_ok=True)
        (tmp_path / name).write_text((ROOT / name).read_text())
    assert quoted["stale"](tmp_path) == [f"README.md: {stale!r} is now {text!r}"]


def test_the_rolling_table_is_the_scripts_output():
    from amb_plant import Config, simulate

    table = _module("rolling_table.py")
    doc = (ROOT / "docs" / "rolling.md").read_text()
    for label, changes in table["CASES"]:
        for model in ("bush", "rolling"):
            s = simulate(Config.load(ROOT / "config/case_study.yaml", changes + [f"bearing.model={model}"])).summary()
            assert table["row"](label if model == "bush" else "", model, s) in doc
