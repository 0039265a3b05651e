"""A user without root and without TeX installs the project and runs the tiny preset.

The scene of a cluster's login node, made here: a throwaway user (no root, no sudo) and a
private mount namespace in which latexmk and dpkg are hidden, so install.sh can neither
find nor install the TeX packages. Needs root to create the user and the namespace (CI
runs as root); skipped elsewhere.
"""

from __future__ import annotations

import os
import shlex
import shutil
import subprocess
import tempfile
import uuid
from pathlib import Path

import pytest

REPOSITORY = Path(__file__).resolve().parents[1]
HIDDEN = ("latexmk", "dpkg")

pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(os.geteuid() != 0 or not all(shutil.which(tool) for tool in ("useradd", "runuser", "unshare")),
                       reason="needs root, useradd, runuser and unshare to make the user and hide TeX"),
]


@pytest.fixture
def user():
    # Not under pytest's tmp_path: its folders are root's alone (mode 700), and a home
    # below them is out of the user's reach.
    base = Path(tempfile.mkdtemp(prefix="bonus-her-user-"))
    base.chmod(0o755)
    name, home = f"bh{uuid.uuid4().hex[:8]}", base / "home"
    subprocess.run(["useradd", "--home-dir", str(home), "--create-home", "--shell", "/bin/bash", name], check=True)
    try:
        yield name, home
    finally:
        subprocess.run(["userdel", "--force", "--remove", name], check=False, capture_output=True)
        shutil.rmtree(base, ignore_errors=True)


def as_user_without_tex(name: str, home: Path, command: str, cwd: Path, timeout: int) -> subprocess.CompletedProcess:
    """`command` run by the user in a mount namespace where latexmk and dpkg are not there."""
    # /dev/null in their place: a file that is there but cannot run, as a broken install leaves.
    hide = "; ".join(f"mount --bind /dev/null {shutil.which(tool)}" for tool in HIDDEN)
    inner = f"cd {cwd} && {command}"
    # The machine's package registry (pip's settings), as a site would give its users.
    registry = " ".join(shlex.quote(f"{key}={value}") for key, value in os.environ.items() if key.startswith("PIP_"))
    script = f"{hide}; exec runuser -u {name} -- env -i HOME={home} PATH=/usr/bin:/bin {registry} bash -c '{inner}'"
    return subprocess.run(["unshare", "--mount", "--propagation", "private", "bash", "-c", script],
                          capture_output=True, text=True, timeout=timeout)


def test_a_user_without_root_or_tex_installs_and_runs_the_tiny_preset(user):
    name, home = user
    checkout = home / "bonus-her"
    tracked = subprocess.run(["git", "ls-files", "-z"], cwd=REPOSITORY, capture_output=True, check=True).stdout
    for relative in tracked.decode().split("\0"):
        if relative and (REPOSITORY / relative).is_file():
            (checkout / relative).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(REPOSITORY / relative, checkout / relative)
    own_pip_settings = Path.home() / ".config" / "pip" / "pip.conf"
    if own_pip_settings.is_file():
        (home / ".config" / "pip").mkdir(parents=True)
        shutil.copy2(own_pip_settings, home / ".config" / "pip" / "pip.conf")
    subprocess.run(["chown", "-R", f"{name}:{name}", str(home)], check=True)

    install = as_user_without_tex(name, home, "bash install.sh", checkout, timeout=1200)
    assert install.returncode == 0, install.stderr[-3000:]
    assert "no latexmk and no root to install it" in install.stderr
    assert "installed: bonus-her" in install.stdout

    run = as_user_without_tex(name, home, ".venv/bin/snakemake --cores 2 --configfile config/tiny.yaml", checkout,
                              timeout=1200)
    assert run.returncode == 0, run.stderr[-3000:]
    assert run.stderr.count("latexmk is not on PATH: paper.pdf is not built") == 1
    assert "bonus-her: finished: tables and figures under results/tiny (no paper.pdf" in run.stderr
    results = checkout / "results" / "tiny"
    assert (results / "table.csv").is_file() and (results / "table.tex").is_file()
    assert (results / "figures" / "learning_curves.pdf").is_file()
    assert not (results / "paper.pdf").exists()
    owners = {path.stat().st_uid for path in (checkout / ".venv").iterdir()}
    assert owners == {int(subprocess.run(["id", "-u", name], capture_output=True, text=True).stdout)}
