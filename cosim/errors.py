"""The errors that reach the user: a UserError as a single line and exit code 2; an FmuCrash
when FMU code dies in the process that watches it."""


class UserError(Exception):
    """Bad input from the user: the message names what is wrong (file, key, FMU, variable)."""

    exit_code = 2


class FmuCrash(RuntimeError):
    """FMU code crashed (a signal) or hung past its time limit in the watched child process that
    ran it; the message names the FMU, the instance, its last call and the time.  The caller lives."""
