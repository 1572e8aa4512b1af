"""Names that become paths: dataset, robot, experiment, task, condition, camera, partition keys and LeRobot feature
keys. Each is checked here, by ``check_name``, wherever it enters: from a config or from the data."""

import re
from pathlib import Path

MAX_NAME = 128
_SLUG = re.compile(rf"^[A-Za-z0-9][A-Za-z0-9_.-]{{0,{MAX_NAME - 1}}}$")


def _why(name) -> str:
    if not isinstance(name, str):
        return f"it is a {type(name).__name__}, not text"
    if not name:
        return "it is empty"
    if any(ord(c) < 32 or ord(c) == 127 for c in name):
        return "it contains a control character"
    if "/" in name or "\\" in name:
        return "it contains a path separator"
    if ".." in name:
        return "it contains '..'"
    if len(name) > MAX_NAME:
        return f"it is {len(name)} characters long (at most {MAX_NAME})"
    return "it has a character other than letters, digits, '_', '-' and '.', or does not start with a letter or digit"


def check_name(name: str, kind: str = "name", where: str | None = None) -> str:
    """``name`` if it is a safe path part: letters, digits, '_', '-' and '.', starting with a letter or digit, no
    '..', at most ``MAX_NAME`` characters. Otherwise a ``ValueError`` that names ``where`` (the file and key it came
    from), the kind of name and what is wrong with it."""
    if not isinstance(name, str) or not _SLUG.match(name) or ".." in name:
        prefix = f"{where}: " if where else ""
        raise ValueError(
            f"{prefix}invalid {kind} name {name!r}: {_why(name)}; a {kind} name becomes part of a file path, so use "
            "letters, digits, '_', '-' and '.', starting with a letter or digit"
        )
    return name


def check_names(names, kind: str, where: str) -> list[str]:
    """``check_name`` on each of ``names`` (a list, or a mapping's keys)."""
    return [check_name(n, kind, where) for n in names]


def check_storage_root(path) -> Path:
    """Refuse a storage root with ``$``, ``{``, ``}`` or ``,``: config and CLI layers could read them as
    interpolations or list separators, and a path should mean only itself."""

    text = str(path)
    bad = sorted(
        {c for c in text if c in "${},"} | ({"control characters"} if any(ord(c) < 32 for c in text) else set())
    )
    if bad:
        raise ValueError(
            f"storage root {text!r} contains {bad}; choose a plain path (letters, digits, '/', '.', '_', '-')"
        )
    return Path(text)
