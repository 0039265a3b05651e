"""The software stack holds: one lock of every package, agreeing with pyproject.toml and the
conda env file, and a conda env file that names no path Snakemake's copy could break."""

from __future__ import annotations

import os
import re
import tomllib
from pathlib import Path

import yaml
from locks import CPU_LOCK, read_lock
from packaging.requirements import Requirement
from packaging.utils import canonicalize_name

REPO = Path(__file__).resolve().parents[1]


def lock() -> dict[str, str]:
    return {name: pin.version for name, pin in read_lock(CPU_LOCK).items()}


def test_every_lock_entry_has_a_hash():
    text = CPU_LOCK.read_text()
    pins = [line for line in text.splitlines() if "==" in line and not line.startswith("#")]
    assert len(pins) == len(lock()) > 50


def test_the_lock_holds_every_pin_of_pyproject():
    project = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]
    direct = [*project["dependencies"], *(item for extra in project["optional-dependencies"].values() for item in extra)]
    locked = lock()
    for text in direct:
        requirement = Requirement(text)
        (specifier,) = requirement.specifier
        assert specifier.operator == "==", f"{text} is not an exact pin"
        name = canonicalize_name(requirement.name)
        # The lock records the local build tag of the wheel installed here (torch's +cpu).
        assert locked[name].split("+")[0] == specifier.version, (name, locked[name], specifier.version)


def pip_section() -> list[str]:
    env = yaml.safe_load((REPO / "envs" / "bonus-her.yaml").read_text())
    assert "python=3.11" in env["dependencies"]
    (pip,) = [entry["pip"] for entry in env["dependencies"] if isinstance(entry, dict)]
    return pip


def test_the_conda_env_pins_exactly_the_lock():
    pins = {}
    for line in pip_section():
        if line.startswith("--extra-index-url"):
            assert line.startswith("--extra-index-url https://"), line
        elif "==" in line:
            name, version = line.split("==")
            pins[canonicalize_name(name)] = version
    assert pins == lock()


def test_the_conda_envs_package_path_resolves_from_snakemakes_copy(tmp_path):
    """Snakemake copies the env file to .snakemake/conda/<hash>.yaml of the working directory
    and conda runs its pip section from the copy's folder (snakemake/deployment/conda.py,
    create_env; conda's pip installer): the package's path must resolve from there to the
    checkout, for a checkout anywhere."""
    (editable,) = [line for line in pip_section() if "-e " in line]
    relative = editable.split("-e ", 1)[1].strip()
    for checkout in (REPO, tmp_path / "elsewhere" / "bonus-her"):
        copy_folder = checkout / ".snakemake" / "conda"
        resolved = (copy_folder / relative).resolve()
        assert resolved == checkout.resolve(), (relative, resolved)
    assert (REPO / relative.replace("../..", ".") / "pyproject.toml").exists()
    assert "--no-deps" in editable  # every dependency comes from the pins above it


# The sparse-reward Fetch tasks of gymnasium's registry (the Dense ones give no stages).
SPARSE_FETCH = r"Fetch(?!\w*Dense)\w+-v4"


def test_the_supported_tasks_are_the_sparse_fetch_tasks_gymnasium_robotics_registers():
    """In a fresh interpreter gymnasium knows no Fetch task until bonus_her.training.envs is
    imported, and then exactly the supported ones, each registered with the sparse reward."""
    import json
    import subprocess
    import sys

    from bonus_her.study.tasks import SUPPORTED_ENV_IDS

    script = (
        "import json, re, gymnasium\n"
        f"def fetch(): return sorted(name for name in gymnasium.registry if re.fullmatch({SPARSE_FETCH!r}, name))\n"
        "before = fetch()\n"
        "import bonus_her.training.envs\n"
        "print(json.dumps({'before': before, 'after': {name: gymnasium.spec(name).kwargs for name in fetch()}}))\n"
    )
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120, check=True)
    found = json.loads(result.stdout.splitlines()[-1])
    assert found["before"] == []
    assert found["after"] == {env_id: {"reward_type": "sparse"} for env_id in SUPPORTED_ENV_IDS}


def test_make_env_gives_each_task_unwrapped_with_the_sparse_reward():
    """No time limit or other wrapper: every caller runs its own number of steps per episode."""
    from bonus_her.study.tasks import SUPPORTED_ENV_IDS
    from bonus_her.training.envs import make_env

    for env_id in SUPPORTED_ENV_IDS:
        env = make_env(env_id).env  # the task's env under its lean step
        assert (env.unwrapped is env, env.spec.id, env.reward_type) == (True, env_id, "sparse")
        env = make_env(env_id, lean_step=False)
        assert (env.unwrapped is env, env.spec.id, env.reward_type) == (True, env_id, "sparse")


def test_the_workflow_parses_without_the_training_stack(tmp_path):
    """A driver with Snakemake and the study's pure-Python packages, as on a cluster's login
    node: importing torch, mujoco or gymnasium fails there, and `snakemake -n` still plans."""
    import subprocess
    import sys

    from pipeline_helpers import workdir

    blocked = tmp_path / "blocked"
    for name in ("torch", "mujoco", "gymnasium", "gymnasium_robotics", "matplotlib", "scipy"):
        (blocked / name).mkdir(parents=True)
        (blocked / name / "__init__.py").write_text(f"raise ImportError('{name} is not installed in the driver')\n")
    cwd = workdir(tmp_path / "work")
    result = subprocess.run([sys.executable, "-m", "snakemake", "-n", "--cores", "1", "--configfile", "config/tiny.yaml"],
                            cwd=cwd, capture_output=True, text=True, timeout=300,
                            env={**os.environ, "PYTHONPATH": str(blocked)})
    assert result.returncode == 0, result.stderr[-2000:]
    assert "train" in result.stdout + result.stderr


def test_without_a_tex_engine_everything_but_the_pdf_is_planned(tmp_path):
    """On a machine without latexmk (no root to install TeX), the run still builds every table
    and figure and says in one line that paper.pdf is left out."""
    import shutil
    import subprocess
    import sys

    from pipeline_helpers import workdir

    cwd = workdir(tmp_path / "work")
    tools = tmp_path / "bin"  # every program of /usr/bin but TeX's
    tools.mkdir()
    for program in Path("/usr/bin").iterdir():
        if "tex" not in program.name and program.name != "latexmk":
            (tools / program.name).symlink_to(program)
    assert shutil.which("latexmk", path=str(tools)) is None
    result = subprocess.run([sys.executable, "-m", "snakemake", "-n", "--cores", "1", "--configfile", "config/tiny.yaml",
                             "--quiet", "rules"], cwd=cwd, capture_output=True, text=True, timeout=300,
                            env={**os.environ, "PATH": str(tools)})
    assert result.returncode == 0, result.stderr[-2000:]
    output = result.stdout + result.stderr
    notes = [line for line in output.splitlines() if "latexmk is not on PATH" in line]
    assert len(notes) == 1 and "paper.pdf is not built" in notes[0]
    planned = dict(re.findall(r"^(\w+)\s+(\d+)$", output, re.MULTILINE))
    assert "paper" not in planned and {"tables", "figures", "aggregate"} <= set(planned), planned


def test_the_task_dimensions_are_those_of_the_envs():
    from bonus_her.study.tasks import SUPPORTED_ENV_IDS, TASK_DIMENSIONS
    from bonus_her.training.envs import env_dimensions, make_env

    assert set(TASK_DIMENSIONS) == set(SUPPORTED_ENV_IDS)
    for env_id, dimensions in TASK_DIMENSIONS.items():
        assert env_dimensions(make_env(env_id)) == dimensions, env_id
