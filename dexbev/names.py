"""Names that become paths (robot, dataset, experiment): slug-like, validated once here."""

import re
from pathlib import Path

_SLUG = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,127}$")


def check_name(name: str, kind: str = "name") -> str:
    """Refuse names with '/', '..', control characters, commas or '|' (DESIGN.md §5, §7)."""
    if not isinstance(name, str) or not _SLUG.match(name) or ".." in name:
        raise ValueError(
            f"invalid {kind} name {name!r}: use letters, digits, '_', '-' and '.', starting with a letter or digit"
        )
    return name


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
