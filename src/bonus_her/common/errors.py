"""The one exception type that the command line turns into a one-line message, and the
one line an operating-system error gets."""

# Seeds are 32-bit: every generator the trainer seeds (numpy, torch, the envs) takes them.
MAX_SEED = 2**32 - 1


class UserError(Exception):
    """Bad input from the user: the message names the bad value and what is allowed."""


def os_error_line(error: OSError) -> str:
    """A full disk, a read-only directory, a vanished file: the system's own words, naming the file."""
    where = f"cannot use {str(error.filename)!r}: " if error.filename else ""
    return f"{where}{error.strerror or error}"
