"""Errors that the command line reports as bad input (exit code 2, one line)."""


class ScenarioError(ValueError):
    """A scenario, an override or another user input is invalid. The message is one line."""


class UsageError(ValueError):
    """A command-line request cannot be carried out as given (bad directory, busy port, ...)."""
