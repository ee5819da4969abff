"""What env/run shares of the host with the command it runs.

env/run enters the project's environment with only some of the host in sight:
the checkout, the working directory, and the folder of every absolute path on
its command line that lies outside the environment's own folders. The rest of
the host is not there, and the environment's /tmp is the command's own, gone
when it ends. env/run names what it shares in JOINT_ENV_SHARED, so that a path
out of sight is reported for what it is, not as "not found", and an output
folder whose results would be lost is refused before the run starts.
"""

from __future__ import annotations

import os
import pathlib

SHARED_VARIABLE = "JOINT_ENV_SHARED"


def shared_folders() -> list[pathlib.Path] | None:
    """The host folders env/run shares with this command; None outside env/run
    (JOINT_ENV=host, or a command started some other way), where all is in sight."""
    value = os.environ.get(SHARED_VARIABLE)
    if not value:
        return None
    return [pathlib.Path(p) for p in value.split(":") if p]


def out_of_reach(path: str | os.PathLike) -> str | None:
    """Why `path` is not the host's own inside env/run, or None if it is.

    Args:
        path: a file or folder, absolute or relative to the working directory.

    Returns:
        None where the path lies in a shared folder (or outside env/run), else a
        sentence saying why it is out of reach and how to bring it within.
    """
    shared = shared_folders()
    if shared is None:
        return None
    whole = pathlib.Path(os.path.abspath(path))
    if any(whole == folder or folder in whole.parents for folder in shared):
        return None
    return (
        f"{whole} is outside what env/run shares with the environment: "
        f"{', '.join(map(str, shared))}, and the folder of each absolute path on the "
        "command line where that folder exists and is not one of the environment's own "
        "(/, /usr, /tmp, ...: the environment's /tmp is private to the command, and what "
        "is written there is lost when it ends). Name the path on the command line with "
        "its folder created first (mkdir -p), or put it below the checkout, the working "
        "directory or your home"
    )
