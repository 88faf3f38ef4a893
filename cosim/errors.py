"""The one error type that reaches the user as a single line and exit code 2."""


class UserError(Exception):
    """Bad input from the user: the message names what is wrong (file, key, FMU, variable)."""

    exit_code = 2
