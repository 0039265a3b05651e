"""The one exception type that the command line turns into a one-line message."""

# Seeds are 32-bit: every generator the trainer seeds (numpy, torch, the envs) takes them.
MAX_SEED = 2**32 - 1


class UserError(Exception):
    """Bad input from the user: the message names the bad value and what is allowed."""
