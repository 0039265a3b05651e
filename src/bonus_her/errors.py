"""The one exception type that the command line turns into a one-line message."""


class UserError(Exception):
    """Bad input from the user: the message names the bad value and what is allowed."""
