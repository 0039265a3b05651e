"""A YAML file of settings, read once: the config files of the CLI and of the study."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from bonus_her.common.errors import UserError


def read_mapping(path: Path, expected: str) -> dict[str, Any]:
    """The mapping in the YAML file at `path` ({} when the file is empty), or one UserError
    line naming the file; `expected` says what it should be, e.g. "a YAML file of training
    settings"."""
    path = Path(path)
    if path.is_dir():
        raise UserError(f"config file {str(path)!r} is a directory; expected {expected}")
    if not path.is_file():
        raise UserError(f"config file {str(path)!r} does not exist")
    try:
        mapping = yaml.safe_load(path.read_text())
    except UnicodeDecodeError:
        raise UserError(f"config file {str(path)!r} is not text; expected {expected}") from None
    except yaml.YAMLError as error:
        raise UserError(f"config file {str(path)!r} is not valid YAML: {' '.join(str(error).split())}") from None
    except ValueError as error:  # an integer of more digits than Python reads (4,300)
        raise UserError(f"config file {str(path)!r} holds a number too long to read ({str(error).split(';')[0]}); "
                        "no setting takes more than 20 digits") from None
    if mapping is None:
        return {}
    if not isinstance(mapping, dict):
        raise UserError(f"config file {str(path)!r} must hold a mapping of key: value; expected {expected}")
    return mapping
