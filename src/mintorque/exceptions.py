"""Errors raised by mintorque.

Every error a user can cause by what they ask for derives from :class:`MintorqueError`;
the command line turns it into one line on stderr and exit status 2.
"""

from __future__ import annotations


class MintorqueError(Exception):
    """Base class of the errors that describe bad input rather than a bug."""


class ConfigError(MintorqueError):
    """An experiment description (TOML file or keyword) that cannot be used."""


class WorkspaceError(MintorqueError):
    """A task that leaves the robot's reachable workspace."""


class SingularityError(MintorqueError):
    """A configuration where the task Jacobian loses rank."""
