# The environment every rule declares (`snakemake --sdm conda`). Its pip section pins the
# same versions as pyproject.toml and envs/requirements.txt; the last line installs the
# bonus_her package itself from the repository (paths are relative to this file's folder).
# LaTeX for the paper rule comes from the system (Debian texlive packages, see .ci/run).
channels:
  - conda-forge
dependencies:
  - python=3.11
  - pip
  - pip:
      - -r requirements.txt
      - -e ..
