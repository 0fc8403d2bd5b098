"""The one user-error type: input the user can fix (a name, a spec, a setting, a path, a file's contents).

The CLI prints a ``UserError`` as one line and exits 2 (``videoworld --debug ...`` shows its trace);
any other exception that escapes a command is a bug and keeps its traceback. The subclasses also derive
from the built-in error a caller would expect, so ``except ValueError`` keeps working.
"""

from __future__ import annotations


class UserError(Exception):
    """Input the user can fix; the message says what and where (file, line, option)."""


class BadValue(UserError, ValueError):
    """A name, spec, option or file content that is not one the project knows."""


class NotFound(UserError, FileNotFoundError):
    """A path the user named that does not exist or is not the kind of folder asked for."""


class AlreadyExists(UserError, FileExistsError):
    """An output that would overwrite finished work (choose another ``--out`` or resume)."""
