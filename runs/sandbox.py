"""What env/run shares of the host with the command it runs.

env/run enters the project's environment with only some of the host in sight:
the checkout, the working directory, and the folder of every absolute path on
its command line that lies outside the environment's own folders. The rest of
the host is not there, and the environment's /tmp is the command's own, gone
when it ends. env/run names what it shares in JOINT_ENV_SHARED, and the paths
on its command line that it could not share in JOINT_ENV_UNSHARED, so that a
path out of sight is reported for what it is, not as "not found", and results
that a user asked for on the host, but that would stay in the environment, are
refused before the run starts. A scratch folder the command makes for itself
below its private /tmp (a test's, a benchmark's) is its own business.
"""

from __future__ import annotations

import os
import pathlib

SHARED_VARIABLE, UNSHARED_VARIABLE = "JOINT_ENV_SHARED", "JOINT_ENV_UNSHARED"

WHAT_IS_SHARED = (
    "env/run shares with the environment only the checkout, the working directory "
    "and the folder of each absolute path on its command line where that folder "
    "exists and is not one of the environment's own (/, /usr, /tmp, ...: the "
    "environment's /tmp is private to the command, and what is written there is lost "
    "when it ends). Create the path's folder first (mkdir -p), or put it below the "
    "checkout, the working directory or your home"
)


def _paths(variable: str) -> list[pathlib.Path] | None:
    value = os.environ.get(variable)
    return None if value is None else [pathlib.Path(p) for p in value.split(":") if p]


def _below(path: pathlib.Path, folders: list[pathlib.Path]) -> bool:
    return any(path == folder or folder in path.parents for folder in folders)


def lost_on_exit(path: str | os.PathLike) -> str | None:
    """Why what is written at `path` would not reach the host, or None.

    Args:
        path: a file or folder named on env/run's command line, absolute or relative.

    Returns:
        A sentence where env/run was asked for `path` (it lies at or below a path
        on its command line) and could not share it; None otherwise, and outside
        env/run (JOINT_ENV=host, another way in), where all is in sight.
    """
    unshared = _paths(UNSHARED_VARIABLE)
    whole = pathlib.Path(os.path.abspath(path))
    if not unshared or not _below(whole, unshared):
        return None
    return f"{whole} was named on env/run's command line but is not shared: {WHAT_IS_SHARED}"


def out_of_reach(path: str | os.PathLike) -> str | None:
    """Why `path` may be missing from the environment's view of the host, or None.

    Args:
        path: a file or folder, absolute or relative to the working directory.

    Returns:
        The reason of lost_on_exit, or, where the path lies outside every shared
        folder, a sentence saying so; None where it lies in one, or outside env/run.
    """
    why = lost_on_exit(path)
    shared = _paths(SHARED_VARIABLE)
    if why is not None or shared is None:
        return why
    whole = pathlib.Path(os.path.abspath(path))
    if _below(whole, shared):
        return None
    folders = ", ".join(map(str, shared))
    return f"{whole} is outside what env/run shares ({folders}): {WHAT_IS_SHARED}"
