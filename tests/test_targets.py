"""A target outside the study is refused in one line; the study's own are let through."""

from __future__ import annotations

import re
from pathlib import Path

from bonus_her.study.preset import read_study
from bonus_her.study.targets import outside_study_line, study_wildcards

REPO = Path(__file__).resolve().parents[1]
TINY = read_study(REPO, [REPO / "config" / "tiny.yaml"])
CELLS = "results/tiny/cells"


def test_the_studys_own_results_and_other_arguments_pass():
    arguments = ["--cores", "1", f"{CELLS}/P50_B-1_B/seed0/model.safetensors", "--forcerun",
                 f"./{CELLS}/P0_B1_B/seed0/eval/test-seed1002.json", str(REPO / CELLS / "P100_B0_REF/seed0/curve.csv"),
                 "--configfile", "config/tiny.yaml", "results/tiny/table.csv", "results/other/table.csv"]
    assert outside_study_line(arguments, TINY, REPO) is None


def test_a_typod_cell_is_named_with_the_studys_cells():
    assert outside_study_line(["--cores", "1", f"{CELLS}/P50_B5_NG/seed0/model.safetensors"], TINY, REPO) == (
        f"target {CELLS}/P50_B5_NG/seed0/model.safetensors is outside the study: cell P50_B5_NG is not in run "
        "tiny's study; its cells: P50_B-1_B, P100_B0_REF, P0_B1_B")


def test_seeds_and_runs_outside_the_study_are_named():
    assert outside_study_line([f"{CELLS}/P0_B1_B/seed3/train.json"], TINY, REPO) == (
        f"target {CELLS}/P0_B1_B/seed3/train.json is outside the study: training seed 3 is not one of the study's "
        "train_seeds: 0")
    assert outside_study_line([f"{CELLS}/P0_B1_B/seed0/eval/test-seed7.json"], TINY, REPO) == (
        f"target {CELLS}/P0_B1_B/seed0/eval/test-seed7.json is outside the study: test seed 7 is not one of the "
        "study's test_seeds: 1001, 1002")
    target = str(REPO / "results/mine/cells/P0_B1_B/seed0/model.safetensors")
    assert outside_study_line(["--forcerun", target], TINY, REPO) == (
        f"target {target} is outside the study: it is a result of run mine, and this config's run is tiny: give the "
        "--configfile of run mine, after the targets")


def test_a_long_list_of_cells_is_cut_short():
    paper = read_study(REPO)
    line = outside_study_line(["results/paper/cells/P1_B5_NG/seed0/model.safetensors"], paper, REPO)
    assert line.endswith("P50_B-10_NG, P70_B-10_NG, P90_B-10_NG and 64 more") and "\n" not in line


def test_the_wildcards_match_the_studys_cells_and_seeds_only():
    wildcards = {name: re.compile(pattern) for name, pattern in study_wildcards(TINY).items()}
    assert [cell.dirname for cell in TINY.cells] == ["P50_B-1_B", "P100_B0_REF", "P0_B1_B"]
    assert all(wildcards["cell"].fullmatch(cell.dirname) for cell in TINY.cells)
    assert not any(wildcards["cell"].fullmatch(name) for name in ("P50_B5_NG", "P50_B-1_BX", "P0_B1_B|x", ""))
    assert wildcards["seed"].fullmatch("0") and not wildcards["seed"].fullmatch("1")
    assert all(wildcards["test_seed"].fullmatch(seed) for seed in ("1001", "1002"))
    assert not wildcards["test_seed"].fullmatch("1003")


def test_the_readme_puts_a_target_before_the_configfile():
    commands = [line for line in (REPO / "README.md").read_text().splitlines()
                if line.startswith(".venv/bin/snakemake") and "--configfile" in line and "/cells/" in line]
    assert commands, "the README shows no snakemake command with a target and a --configfile"
    for command in commands:
        words = command.split("#")[0].split()
        target = next(index for index, word in enumerate(words) if word.startswith("results/"))
        configfile = words.index("--configfile")
        assert target < configfile or "--" in words[configfile:target], command
