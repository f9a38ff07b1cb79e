"""The ``robodyn`` command: a thin layer over the Python API.

Exit status: 0 on success; 2 on bad input or usage (one line on stderr, no traceback);
1 on an internal error (one line; ``ROBODYN_DEBUG=1`` prints the traceback); 130 on
SIGINT and 143 on SIGTERM (``robodyn: interrupted``), with every temporary file removed.
Long work shows progress bars on a terminal only. Options are checked, and every output
name with them, before any data is read or any work is done.

The package is the application above the library, which never imports it:
:mod:`.commands` assembles the parser from each verb's and holds export and reproduce;
:mod:`.train` train; :mod:`.evaluate` evaluate; :mod:`.predict` predict; :mod:`.motion`
simulate and excite; :mod:`.sweep` the sweep; :mod:`.parser` the parser's rules (an option
given twice is refused) and :mod:`.values` its value types (numbers in a range); :mod:`.data` and :mod:`.logdata` read ``--data``
(datasets and logs, windows, decimation); :mod:`.recipe` the real-log recipe;
:mod:`.robot`, :mod:`.effort` and :mod:`.hybrid` the options that build a robot, the
efforts' scale and a hybrid model; :mod:`.output` what train, evaluate and predict print and
write beyond the scores; :mod:`.common` output checks and ``--robot``; :mod:`.warning_lines`
the one channel of ``robodyn: warning:`` lines.
"""

from __future__ import annotations

import os
import signal
import sys

from .. import interrupt
from ..errors import RobodynError
from .warning_lines import warning_channel

EXIT_OK, EXIT_INTERNAL, EXIT_USAGE, EXIT_SIGINT, EXIT_SIGTERM = 0, 1, 2, 130, 143
_HANDLED = (signal.SIGINT, signal.SIGTERM)


def _on_signal(signum, frame):
    """The first SIGINT/SIGTERM: record the stop request, which robodyn's loops honour at
    their next safe point (:mod:`robodyn.interrupt`); it raises nothing here, so it cannot
    be lost in whatever code the signal interrupted. A second one ends the process at once."""
    if interrupt.requested() is not None:
        _end_now(signum)
    interrupt.request(signum)


def _end_now(signum: int) -> None:
    """End the process now: the temporary files and worker processes of the run go with it."""
    interrupt.remove_temporaries()
    _kill_children()
    os.write(2, b"robodyn: interrupted\n")
    os._exit(128 + signum)


def _kill_children() -> None:
    """SIGKILL this process's children (the workers), as listed by /proc (Linux only)."""
    try:
        tasks = os.listdir("/proc/self/task")
    except OSError:
        return
    for task in tasks:
        try:
            with open(f"/proc/self/task/{task}/children") as f:
                children = [int(pid) for pid in f.read().split()]
        except (OSError, ValueError):
            continue
        for pid in children:
            try:
                os.kill(pid, signal.SIGKILL)
            except OSError:
                pass


def _install_signal_handlers() -> dict:
    """robodyn's handlers for SIGINT and SIGTERM; returns the ones they replace."""
    previous = {signum: signal.getsignal(signum) for signum in _HANDLED}
    for signum in _HANDLED:
        if signum == signal.SIGINT and previous[signum] is signal.SIG_IGN:
            continue  # started with SIGINT ignored (a background job): keep it so
        signal.signal(signum, _on_signal)
    return previous


def _restore_signal_handlers(previous: dict) -> None:
    for signum, handler in previous.items():
        signal.signal(signum, signal.SIG_DFL if handler is None else handler)


__all__ = ["main", "run"]


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split())


#: The warning Python's resource tracker prints at exit for the locks of worker processes
#: that were stopped by an interrupt (the operating system frees them; nothing is lost).
_TRACKER_WARNING = "ignore:resource_tracker:UserWarning"


def _quiet_worker_bookkeeping() -> None:
    """Keep the resource tracker (started with the first worker) to the one-line contract."""
    current = os.environ.get("PYTHONWARNINGS", "")
    if _TRACKER_WARNING not in current:
        os.environ["PYTHONWARNINGS"] = ",".join(filter(None, [current, _TRACKER_WARNING]))


def _stop_workers() -> None:
    """End the worker processes of an interrupted run before this process exits (a second
    signal meanwhile ends everything at once, :func:`_on_signal`)."""
    if "robodyn.parallel" in sys.modules:
        sys.modules["robodyn.parallel"].shutdown_workers()


def _is_robodyn_error(exc: BaseException) -> bool:
    """True for the errors robodyn raises on purpose: bad input or usage (exit 2)."""
    return isinstance(exc, RobodynError)


def main(argv: list[str] | None = None) -> int:
    """Run the CLI; returns the exit status (also used as the console script).

    SIGINT and SIGTERM are handled while it runs (see :func:`_on_signal`); the handlers it
    replaced are back in place when it returns, after the clean-up.
    """
    interrupt.clear()
    previous = _install_signal_handlers()
    try:
        with warning_channel():
            return _run_verb(argv)
    finally:
        _restore_signal_handlers(previous)
        interrupt.clear()


def _run_verb(argv: list[str] | None) -> int:
    try:
        _quiet_worker_bookkeeping()
        # everything else is imported here, inside the handlers: an interrupt while robodyn
        # loads ends like any other, with one line
        from .commands import COMMANDS, build_parser  # deferred: within the signal handlers (see above)

        parser = build_parser()
        try:
            args = parser.parse_args(argv)
        except SystemExit as exc:  # usage errors (2), --help and --version (0): return, as documented
            if exc.code is None:
                return EXIT_OK
            return exc.code if isinstance(exc.code, int) else EXIT_USAGE
        interrupt.check()  # a signal while robodyn loaded: no work begins
        COMMANDS[args.command](args)
    except interrupt.Interrupted as exc:
        _stop_workers()
        print("robodyn: interrupted", file=sys.stderr)
        return EXIT_SIGINT if exc.signum == signal.SIGINT else EXIT_SIGTERM
    except Exception as exc:
        if interrupt.requested() is not None:  # an error on the way out of an interrupted run
            _stop_workers()
            print("robodyn: interrupted", file=sys.stderr)
            return EXIT_SIGINT if interrupt.requested() == signal.SIGINT else EXIT_SIGTERM
        if _is_robodyn_error(exc):
            print(f"robodyn: error: {_one_line(exc)}", file=sys.stderr)
            return EXIT_USAGE
        # an internal error: keep the trace for a bug report
        if os.environ.get("ROBODYN_DEBUG"):
            import traceback  # deferred: traceback, only for an internal error with ROBODYN_DEBUG

            traceback.print_exc()
        print(f"robodyn: internal error: {type(exc).__name__}: {_one_line(exc)[:300]} "
              "(set ROBODYN_DEBUG=1 for the traceback)", file=sys.stderr)
        return EXIT_INTERNAL
    # a signal after the verb's last safe point: its work is done and its output in place
    return EXIT_OK


def run() -> None:
    """The ``robodyn`` console script and ``python -m robodyn``: :func:`main`, then exit.

    After an interrupt the process ends with ``os._exit`` once its clean-up is done and its
    output flushed: an extension module that ran Python code while the signal arrived can
    leave the interpreter marked "interrupted", which would otherwise turn exit status 130
    into a death by SIGINT at shutdown.
    """
    if signal.getsignal(signal.SIGINT) is signal.default_int_handler:
        # the operating system's default until main's own handler is in: a Ctrl-C while
        # Python loads robodyn ends it as any program, never with a KeyboardInterrupt trace
        signal.signal(signal.SIGINT, signal.SIG_DFL)
    code = main()
    if code in (EXIT_SIGINT, EXIT_SIGTERM):
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    sys.exit(code)


if __name__ == "__main__":
    run()
