"""Facts the docs state once, where they are measured, and that the other files only point to."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# A sentence about the quick preset (or the main job) that gives a duration in minutes:
# "about ten minutes", "(~10 min)", "9.5 minutes".
QUICK_MINUTES = re.compile(r"(quick|main job)[^.]*?\b(\d+(\.\d+)?|ten|fifteen|twenty)\s*(min|minutes)\b",
                           re.IGNORECASE)


def _text(relative: str) -> str:
    return (ROOT / relative).read_text()


def _quick_time_claims(relative: str) -> list[str]:
    """Where a file gives the quick preset's time in minutes (comment marks and line breaks
    joined into one text)."""
    text = " ".join(line.lstrip("# ") for line in _text(relative).splitlines())
    return [match.group(0) for match in QUICK_MINUTES.finditer(text)]


def test_the_quick_presets_time_is_given_once_where_it_is_measured():
    """It was 20 minutes (README), about ten (quick.yaml, Snakefile) and 9.5 or 14
    (CLUSTER.md). Now docs/CLUSTER.md gives the measurement, in seconds, and the rest point there."""
    for relative in ("README.md", "config/quick.yaml", "Snakefile", "docs/CLUSTER.md", "docs/DEVELOPMENT.md"):
        assert _quick_time_claims(relative) == [], relative
    assert "## Where the quick preset's time goes" in _text("docs/CLUSTER.md")
    assert "docs/CLUSTER.md#where-the-quick-presets-time-goes" in _text("README.md")
    for relative in ("config/quick.yaml", "Snakefile"):
        assert "docs/CLUSTER.md" in _text(relative), relative


def test_no_file_says_a_changed_setting_retrains_every_cell():
    """A changed training setting stops the run unless replace_finished is set (README's
    caching table); config.yaml and rule train said it retrains every cell."""
    files = ["config.yaml", "Snakefile", "README.md", *map(str, Path(ROOT).glob("workflow/rules/*.smk")),
             *map(str, Path(ROOT).glob("docs/*.md")), *map(str, Path(ROOT).glob("config/*.yaml"))]
    saying = [name for name in files
              if re.search(r"retrains\s+(#\s*)?every\s+(#\s*)?cell", Path(ROOT, name).read_text(), re.IGNORECASE)]
    assert saying == []
