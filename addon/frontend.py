"""What the command lines share (no ``bpy``): the program name, exit codes, usage errors,
turning settings into arguments, interruption and log lines."""

from __future__ import annotations

import argparse
import os
import sys

from .core.options import OptionError, check_value, settings_of

PROG = "average-actions"
EXIT_CODES = {0: "done", 1: "anything else (a bug: please report it)", 2: "bad input or settings",
              3: "rendering failed", 4: "dataset: some groups failed (their rows in OUT/index.json)",
              130: "interrupted (Ctrl-C or SIGTERM); nothing was changed"}


class UsageError(Exception):
    """Bad input or settings: reported as one line, exit status 2."""


def option_type(fn):
    """``fn`` as an argparse type: an :class:`OptionError` becomes the usage error's text."""
    def parse(text):
        try:
            return fn(text)
        except OptionError as exc:
            raise argparse.ArgumentTypeError(str(exc).split(": ", 1)[1])

    parse.__name__ = fn.__name__
    return parse


def _arg_type(name, s, kind):
    flag = "--" + name.replace("_", "-")

    def parse(text):
        try:
            value = text if kind == "str" or (s.optional and text == s.none_label) else \
                int(text) if kind == "int" else float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"expected {'a whole number' if kind == 'int' else 'a number'}, got {text[:40]!r}")
        return check_value(flag, s, kind, value)

    parse.__name__ = kind
    return option_type(parse)


def _help(s, default) -> str:
    text = s.help
    if s.choices:
        text += "; " + ", ".join(f"{v}: {d[:1].lower() + d[1:]}" for v, _label, d in s.choices)
    shown = s.none_label if default is None else default
    unit = f" {s.unit}" if s.unit and not s.choices and default is not None else ""
    bounds = [f"{op} {v:.6g}" if isinstance(v, float) else f"{op} {v}" for op, v in ((">" if s.exclusive_minimum else ">=", s.minimum), ("<=", s.maximum))
              if v is not None and not s.choices]
    limits = f"; {' and '.join(bounds)}{f' {s.unit}' if s.unit else ''}" if bounds else ""
    return f"{text} (default: {shown}{unit}{limits})".replace("%", "%%")


class Parser(argparse.ArgumentParser):
    """argparse with usage errors as one line (the setting and what is wrong), exit status 2."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message} (see --help)\n")


def command_parser(prog: str, description: str) -> Parser:
    """A command's :class:`Parser`, its help ending with the exit codes."""
    codes = "\n".join(f"  {k:<4} {v}" for k, v in EXIT_CODES.items())
    return Parser(prog=prog, description=description, formatter_class=argparse.RawDescriptionHelpFormatter,
                  epilog=f"exit status:\n{codes}")


def add_options(parser, options_cls, given_only=False) -> None:
    """One argument per setting of ``options_cls`` that has a command-line flag; ``given_only``:
    the parsed arguments hold only the settings given (the others are not set at all)."""
    for name, (s, default, kind) in settings_of(options_cls).items():
        if s.cli == "":
            continue
        flag = s.cli or "--" + name.replace("_", "-")
        kind = (kind if isinstance(kind, str) else kind.__name__).replace("| None", "").strip()
        absent = argparse.SUPPRESS if given_only else default
        if s.choices:
            parser.add_argument(flag, dest=name, choices=s.values, default=absent, help=_help(s, default))
        elif kind == "bool":  # a flag that turns the default over
            text = f"do not {s.help} (default: do)" if default else f"{s.help} (default: off)"
            parser.add_argument(s.cli or "--" + "no-" * bool(default) + name.replace("_", "-"), dest=name,
                                action="store_false" if default else "store_true", default=absent,
                                help=text.replace("%", "%%"))
        else:
            metavar = "N" if kind == "int" else "X"
            parser.add_argument(flag, dest=name, type=_arg_type(name, s, kind), default=absent,
                                metavar=metavar, help=_help(s, default))


def estimate_bytes(inputs) -> int:
    """About how much a run writes: the report and metrics grow with the takes' size."""
    total = sum(os.path.getsize(p) for p in inputs)
    return 2 * total + 4 * 1024 * 1024


class Interrupted(BaseException):
    """SIGTERM, turned into an exception so that the run unwinds and cleans up."""


def _on_sigterm(_signum, _frame):
    raise Interrupted()


def log(msg: str) -> None:
    print(f"[{PROG}] {msg}", file=sys.stderr, flush=True)


def write_set(out, write):
    """``write(out.staging)`` written as the output set ``out``; its commit's summary. Logs what a
    killed run left there, repaired."""
    with out:
        for line in out.recovered:
            log(line)
        with out.writing():
            write(out.staging)
        return out.commit()


def guarded(body) -> int:
    """Run ``body()`` (which returns an exit status) the way every command line does: SIGTERM
    unwinds like Ctrl-C; bad input or settings print one line and give 2; an interruption prints
    one line and gives 130; a closed output pipe prints nothing and gives 141, as for SIGPIPE."""
    import signal
    import threading

    from .outputs import OutputError

    main = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGTERM, _on_sigterm) if main else None
    try:
        return int(body())
    except BrokenPipeError:  # the reader of the output left (``... --list | head``): stop quietly
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # nothing more to flush at exit
        return 141  # 128 + SIGPIPE, as a shell reports a tool its pipe stopped
    except (UsageError, OutputError, ValueError, OSError) as exc:  # ValueError: BvhError, OptionError ...
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return 2
    except (KeyboardInterrupt, Interrupted):
        print(f"{PROG}: interrupted; the output folder was left as it was", file=sys.stderr)
        return 130
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)
