"""The ``robodyn`` command: a thin layer over the Python API.

Exit status: 0 on success; 2 on bad input or usage (one line on stderr, no traceback);
1 on an internal error (one line; ``ROBODYN_DEBUG=1`` prints the traceback); 130 on
SIGINT and 143 on SIGTERM (``robodyn: interrupted``), with every temporary file removed.
Long work shows progress bars on a terminal only. Options are checked, and every output
name with them, before any data is read or any work is done.
"""

from __future__ import annotations

import signal
import sys

EXIT_OK, EXIT_INTERNAL, EXIT_USAGE, EXIT_SIGINT, EXIT_SIGTERM = 0, 1, 2, 130, 143


class _Terminated(BaseException):
    """SIGTERM, raised where the process is, so that clean-up (``finally``) runs."""


def _on_sigterm(signum, frame):
    raise _Terminated()


def _install_signal_handlers() -> None:
    signal.signal(signal.SIGTERM, _on_sigterm)
    if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
        return  # started with SIGINT ignored (a background job): keep it so
    signal.signal(signal.SIGINT, signal.default_int_handler)


__all__ = ["main", "run"]


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split())


#: The warning Python's resource tracker prints at exit for the locks of worker processes
#: that were stopped by an interrupt (the operating system frees them; nothing is lost).
_TRACKER_WARNING = "ignore:resource_tracker:UserWarning"


def _quiet_worker_bookkeeping() -> None:
    """Keep the resource tracker (started with the first worker) to the one-line contract."""
    import os

    current = os.environ.get("PYTHONWARNINGS", "")
    if _TRACKER_WARNING not in current:
        os.environ["PYTHONWARNINGS"] = ",".join(filter(None, [current, _TRACKER_WARNING]))


def _stop_workers() -> None:
    """End the worker processes of an interrupted run before this process exits."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # a second Ctrl-C must not cut the clean-up short
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    if "robodyn.parallel" in sys.modules:
        sys.modules["robodyn.parallel"].shutdown_workers()


def _is_robodyn_error(exc: BaseException) -> bool:
    """True for the errors robodyn raises on purpose: bad input or usage (exit 2)."""
    from .errors import RobodynError

    return isinstance(exc, RobodynError)


def main(argv: list[str] | None = None) -> int:
    """Run the CLI; returns the exit status (also used as the console script)."""
    import os
    import traceback

    try:
        _install_signal_handlers()
        _quiet_worker_bookkeeping()
        # everything else is imported here, inside the handlers: an interrupt while robodyn
        # loads ends like any other, with one line
        from .commands import COMMANDS, build_parser

        parser = build_parser()
        try:
            args = parser.parse_args(argv)
        except SystemExit as exc:  # usage errors (2), --help and --version (0): return, as documented
            if exc.code is None:
                return EXIT_OK
            return exc.code if isinstance(exc.code, int) else EXIT_USAGE
        COMMANDS[args.command](args)
    except (KeyboardInterrupt, _Terminated) as exc:
        _stop_workers()
        print("robodyn: interrupted", file=sys.stderr)
        return EXIT_SIGINT if isinstance(exc, KeyboardInterrupt) else EXIT_SIGTERM
    except Exception as exc:
        if _is_robodyn_error(exc):
            print(f"robodyn: error: {_one_line(exc)}", file=sys.stderr)
            return EXIT_USAGE
        # an internal error: keep the trace for a bug report
        if os.environ.get("ROBODYN_DEBUG"):
            traceback.print_exc()
        print(f"robodyn: internal error: {type(exc).__name__}: {_one_line(exc)[:300]} "
              "(set ROBODYN_DEBUG=1 for the traceback)", file=sys.stderr)
        return EXIT_INTERNAL
    return EXIT_OK


def run() -> None:
    """The ``robodyn`` console script and ``python -m robodyn``: :func:`main`, then exit.

    After an interrupt the process ends with ``os._exit`` once its clean-up is done and its
    output flushed: an extension module that ran Python code while the signal arrived can
    leave the interpreter marked "interrupted", which would otherwise turn exit status 130
    into a death by SIGINT at shutdown.
    """
    code = main()
    if code in (EXIT_SIGINT, EXIT_SIGTERM):
        import os

        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    sys.exit(code)


if __name__ == "__main__":
    run()
