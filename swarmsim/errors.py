"""Errors that the command line reports in one line: bad input (exit code 2), the engine unavailable (1)."""


class ScenarioError(ValueError):
    """A scenario, an override or another user input is invalid. The message is one line."""


class UsageError(ValueError):
    """A command-line request cannot be carried out as given (bad directory, busy port, ...)."""


class PluginError(UsageError):
    """A plug-in does not import, does not implement its interface, or takes a name already taken."""


class EngineUnavailable(RuntimeError):
    """The compiled engine cannot run on this machine (numba missing, a kernel that does not
    compile). The message is one line naming the platform and the package versions."""
