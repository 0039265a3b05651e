"""The GPU node's lock: envs/requirements.lock with torch's CUDA build, written by
envs/make_cuda_lock.sh. Read here without installing either lock; the index is asked, in the
slow tests, through its listing of each package's files and their sha256 (the simple API,
PEP 691), not by downloading the 3 GB."""

from __future__ import annotations

import json
import re
import subprocess
import tomllib
import urllib.error
import urllib.request

import pytest
from locks import CPU_LOCK, CUDA_LOCK, REPO, read_lock
from packaging.requirements import Requirement
from packaging.tags import compatible_tags, cpython_tags
from packaging.utils import InvalidSdistFilename, canonicalize_name, parse_sdist_filename, parse_wheel_filename
from packaging.version import Version

SCRIPT = REPO / "envs" / "make_cuda_lock.sh"
# What torch's CUDA build brings that its CPU build does not.
CUDA_PACKAGE = re.compile(r"(nvidia|cuda)-[a-z0-9-]+|triton")


def torch_pin() -> str:
    dependencies = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]["dependencies"]
    (specifier,) = next(Requirement(text) for text in dependencies if Requirement(text).name == "torch").specifier
    return specifier.version


def test_the_locks_differ_only_in_torch_and_its_cuda_packages():
    cpu, cuda = read_lock(CPU_LOCK), read_lock(CUDA_LOCK)
    assert set(cpu) <= set(cuda)
    added = sorted(set(cuda) - set(cpu))
    assert [name for name in added if not CUDA_PACKAGE.fullmatch(name)] == []
    assert {"cuda-toolkit", "nvidia-cudnn-cu13", "triton"} <= set(added)
    assert cpu["torch"].version == f"{torch_pin()}+cpu" and cuda["torch"].version == torch_pin()
    assert not cpu["torch"].hashes & cuda["torch"].hashes
    for name in set(cpu) - {"torch"}:
        assert cuda[name].version == cpu[name].version, name
        # The very file installed from the CPU lock is one the CUDA lock allows.
        assert cpu[name].hashes <= cuda[name].hashes, name


def test_the_cuda_locks_header_names_the_script_and_the_resolution_that_wrote_it():
    script = SCRIPT.read_text()
    (uv_version,) = re.findall(r"^uv_version=(\S+)$", script, re.MULTILINE)
    (resolved_before,) = re.findall(r"^resolved_before=(\S+)$", script, re.MULTILINE)
    header = "".join(line for line in CUDA_LOCK.read_text().splitlines(keepends=True) if line.startswith("#"))
    assert f"written by\n# envs/make_cuda_lock.sh (uv {uv_version}, files uploaded before {resolved_before})" in header
    assert "TORCH=cuda bash install.sh" in header and "580 or newer" in header


# --- against the index: slow, and skipped where it cannot be reached -------------------------
# What pip installs on CPython 3.11, Linux x86_64, glibc 2.28 (torch's wheel needs no older).
PLATFORMS = [*(f"manylinux_2_{minor}_x86_64" for minor in range(28, 4, -1)),
             "manylinux2014_x86_64", "manylinux2010_x86_64", "manylinux1_x86_64"]
INSTALLABLE_TAGS = {*cpython_tags((3, 11), platforms=PLATFORMS), *compatible_tags((3, 11), "cp311", platforms=PLATFORMS)}


def index_url() -> str:
    # pip's default index, PyPI, whose simple API lists every file of a package with its sha256.
    from pip._internal.models.index import PyPI

    return PyPI.simple_url


def listing(name: str) -> dict:
    request = urllib.request.Request(f"{index_url()}/{name}/", headers={"Accept": "application/vnd.pypi.simple.v1+json"})
    with urllib.request.urlopen(request, timeout=60) as response:
        return json.load(response)


@pytest.fixture(scope="module")
def index():
    try:
        listing("pip")
    except (urllib.error.URLError, TimeoutError) as error:
        pytest.skip(f"the package index {index_url()} cannot be reached from here: {error}")


def version_of(filename: str) -> tuple[Version, frozenset | None]:
    """A file's version, and its tags (None for a source distribution)."""
    if filename.endswith(".whl"):
        _, version, _, tags = parse_wheel_filename(filename)
        return version, tags
    try:
        return parse_sdist_filename(filename)[1], None
    except InvalidSdistFilename:  # an egg or a Windows installer of an old release
        return Version("0"), None


@pytest.mark.slow
def test_every_pin_of_the_cuda_lock_is_on_the_index_with_its_hashes(index):
    """Each pinned version's files, as the index lists them: the lock's hashes are theirs, none
    of those files is yanked, and one of them installs on CPython 3.11, Linux x86_64."""
    for name, pin in read_lock(CUDA_LOCK).items():
        files = [entry for entry in listing(name)["files"] if version_of(entry["filename"])[0] == Version(pin.version)]
        listed = {entry["hashes"]["sha256"]: entry for entry in files}
        assert pin.hashes <= set(listed), (name, pin.version, sorted(pin.hashes - set(listed)))
        locked = [listed[sha256] for sha256 in pin.hashes]
        assert not [entry["filename"] for entry in locked if entry.get("yanked")], name
        installable = [entry["filename"] for entry in locked
                       if (tags := version_of(entry["filename"])[1]) is None or tags & INSTALLABLE_TAGS]
        assert installable, (name, pin.version, sorted(entry["filename"] for entry in locked))


@pytest.mark.slow
def test_the_cuda_lock_is_what_its_script_writes_now(index, tmp_path):
    rewritten = tmp_path / "requirements-cuda.lock"
    result = subprocess.run(["bash", str(SCRIPT), str(rewritten)], capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stderr[-3000:]
    assert rewritten.read_text() == CUDA_LOCK.read_text()
