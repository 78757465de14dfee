"""User-facing error types.

Every error caused by bad input (a file, a flag, a problem definition) is an
:class:`LgpjaxError`. The command line prints ``str(error)`` on one line and exits
with code 2; library users catch the subclass they care about.

Subsystems define their own subclasses next to the code that raises them
(``lgpjax.symbolic.errors``, ``lgpjax.nlp.problem``, ``lgpjax.data.errors``) so
that a message always names the file, line, field or dataset at fault.
"""

from __future__ import annotations


class LgpjaxError(Exception):
    """Base class of every error the project raises for bad input or an impossible request."""


class ConfigError(LgpjaxError):
    """A configuration value or file (YAML, JSON, flag) is missing, misspelt or out of range."""
