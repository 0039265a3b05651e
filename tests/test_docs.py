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


def test_the_readme_fits_300_lines_and_gives_no_test_count_that_could_drift():
    """It was 309 lines and said 1,068 and 986 tests where the suite collected 1,070 and 988."""
    readme = _text("README.md")
    assert len(readme.splitlines()) <= 300
    assert re.search(r"\b\d[\d,]*\s+tests\b", readme) is None


# An absolute path of a machine: a home, the work disk, a root's or a Mac's home.
MACHINE_PATH = re.compile(r"(?<![\w.:])/(work|home|Users|root)/[\w.-]+")


def test_no_committed_file_carries_a_machines_absolute_path():
    """validation/study/design-choice.md named the checkout it ran in, under the work disk."""
    import subprocess

    listed = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True).stdout.split()
    carrying = []
    for relative in listed:
        path = ROOT / relative
        if path.suffix in (".safetensors", ".pdf", ".png") or not path.is_file():
            continue
        try:
            text = path.read_text()
        except UnicodeDecodeError:
            continue
        carrying += [f"{relative}: {match.group(0)}" for match in MACHINE_PATH.finditer(text)]
    assert carrying == []


def test_the_gpu_partition_is_set_for_a_cells_three_rules_wherever_it_is_said():
    """docs/CLUSTER.md once set it for train alone, which Snakemake refuses for a group."""
    cluster, profile = _text("docs/CLUSTER.md"), _text("profiles/slurm/config.yaml")
    assert "train: slurm_partition: gpu" not in cluster
    assert "comment 4 of `profiles/slurm/config.yaml`" in cluster
    for rule in ("train", "evaluate", "collect_run"):
        assert re.search(rf"#\s+{rule}:\n#\s+slurm_partition: gpu", profile), rule


def test_the_benchmark_configs_reproduce_the_committed_runs_and_point_to_their_measured_cost():
    """The bf16 config said epoch 20 (16,000 episodes) where the committed run trained 12
    (9,600); the configs gave 55 min and 3.5 min where docs/VALIDATION.md measured 58 and 3.6."""
    import json

    import yaml

    bf16 = yaml.safe_load(_text("config/benchmark-push-bf16.yaml"))
    for seed in (0, 1):
        trained = json.loads(_text(f"validation/benchmark/push-bf16/seed{seed}/train.json"))
        assert trained["config"]["episodes"] == bf16["training"]["episodes"] == 9600
    for name in ("push", "push-bf16", "slide"):
        text = _text(f"config/benchmark-{name}.yaml")
        assert re.search(r"\d\s*min\b", text) is None, name
        assert "docs/VALIDATION.md" in text, name
