"""Errors raised by mintorque.

Every error a user can cause by what they ask for derives from :class:`MintorqueError`;
the command line turns it into one line on stderr and the exit status of its class (2: bad
input). A signal unwinds the program as an exception too: Ctrl-C as KeyboardInterrupt (exit
status 130), SIGTERM as :class:`Terminated` (143).
"""

from __future__ import annotations

import signal

#: the signals already turned into an exception in this process (each kind once, `mintorque.entry`)
SIGNALLED: set[int] = set()

INTERRUPTED = "mintorque: interrupted; earlier results are left as they were\n"
TERMINATED = "mintorque: terminated; earlier results are left as they were\n"


class Terminated(BaseException):
    """SIGTERM: unwinds like Ctrl-C, so that what was half written is removed."""


def raise_signalled() -> None:
    """Raise again the exception of a signal that a library swallowed: CasADi turns the
    KeyboardInterrupt raised inside an IPOPT solve into a stopped solve and returns."""
    if signal.SIGTERM in SIGNALLED:
        raise Terminated
    if signal.SIGINT in SIGNALLED:
        raise KeyboardInterrupt


class MintorqueError(Exception):
    """Base class of the errors that describe bad input rather than a bug."""

    #: the command line's exit status for this error
    exit_status = 2


class ConfigError(MintorqueError):
    """An experiment description (TOML file or keyword) that cannot be used."""


class WorkspaceError(MintorqueError):
    """A task that leaves the robot's reachable workspace."""


class SingularityError(MintorqueError):
    """A configuration where the task Jacobian loses rank."""
