"""The project's one exception root; every member also inherits the builtin it refines."""

from __future__ import annotations


class CompanionError(Exception):
    """Root of every error the companion and the emulator raise on purpose."""


class ConfigError(CompanionError, ValueError):
    """A scenario or vehicle file that cannot be used.

    The message names the file, the key and the offending value, on one line.
    """

    def __init__(self, path: str, key: str, problem: str) -> None:
        self.path = path
        self.key = key
        self.problem = problem
        super().__init__(f"{path}: {key}: {problem}")

    def __reduce__(self) -> tuple[type[ConfigError], tuple[str, str, str]]:
        # whole across processes (a campaign's worker): the default pickles the message
        # alone, which this constructor cannot take
        return type(self), (self.path, self.key, self.problem)


class LinkError(CompanionError, ConnectionError):
    """The MAVLink connection could not be opened or used."""


class LinkSettingError(LinkError, ValueError):
    """A connection string or link setting wrong as written (a malformed URL, a port out of
    range, an unreadable signing key file): the user's mistake, not a link that failed."""


class LogError(CompanionError, OSError):
    """A session log that cannot be read or written."""
