"""How every ``python -m dexbev...`` command ends on an error: one paragraph, no traceback.

    python -m dexbev.pipeline sim_lift_panda ...           # error: <what, where, which rule> (exit 1)
    python -m dexbev.pipeline sim_lift_panda --debug ...   # the full traceback as well
    DEXBEV_DEBUG=1 python -m dexbev.pipeline ...            # the same, for every command

Errors of the user's making (bad input, bad config, missing files, a full disk) are printed as the
message the library raised, which names the file, episode, frame and rule. Anything else is a bug:
it prints its type and message and asks for ``--debug``.
"""

from __future__ import annotations

import os
import sys
import textwrap
import traceback

#: Exceptions whose message is the whole story: bad input, bad config, missing or unwritable files.
USER_ERRORS = (ValueError, FileNotFoundError, PermissionError, OSError, KeyError, TypeError)


def debug_requested(argv: list[str]) -> bool:
    return "--debug" in argv or os.environ.get("DEXBEV_DEBUG", "") not in ("", "0", "false")


def run_cli(main, argv: list[str] | None = None) -> int:
    """Run ``main(argv)`` (``argv`` without ``--debug``) and turn an exception into a one-paragraph message."""
    argv = list(sys.argv[1:] if argv is None else argv)
    debug = debug_requested(argv)
    argv = [a for a in argv if a != "--debug"]
    try:
        return int(main(argv) or 0)
    except KeyboardInterrupt:
        print("interrupted; rerun the same command to resume", file=sys.stderr)
        return 130
    except Exception as err:  # noqa: BLE001  the one place errors become messages
        if debug:
            traceback.print_exc()
        print(error_paragraph(err, debug), file=sys.stderr)
        return 1


def error_paragraph(err: BaseException, debug: bool = False) -> str:
    """``error: <message>`` on one paragraph (wrapped at 100 columns), plus how to see more."""
    message = " ".join(str(err).split()) or type(err).__name__
    if isinstance(err, KeyError):
        message = f"missing key {message}"
    if not isinstance(err, USER_ERRORS):
        message = f"{type(err).__name__}: {message} (an internal error; rerun with --debug and report the traceback)"
    elif not debug:
        message += " (rerun with --debug for the traceback)"
    return textwrap.fill(f"error: {message}", width=100, subsequent_indent="  ")
