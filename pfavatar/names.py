"""Names that become folder names and tokens: subjects, variants, benchmark sets, try-on edits."""

from __future__ import annotations

import re

from pfavatar.errors import ConfigError

SAFE_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_-]{0,63}$")


def check_subject_name(name: str) -> str:
    """Subject names become folder names and tokens: refuse anything not a safe identifier."""
    if not isinstance(name, str) or not SAFE_NAME.match(name):
        raise ConfigError(
            f"subject name {name!r} is not a safe identifier "
            "(letters, digits, '_' or '-', starting with a letter, at most 64 characters)"
        )
    return name
