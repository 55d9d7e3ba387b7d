"""User-facing errors: raised with a message that names the file/key and the problem.

Entry points catch `PfavatarError` and print only its message (no traceback), exit code 2.
"""


class PfavatarError(Exception):
    """An error the user can fix (bad input, bad config, missing weights)."""


class ConfigError(PfavatarError):
    """A config key or value is invalid."""


class InputError(PfavatarError):
    """An input file or folder is unusable."""
