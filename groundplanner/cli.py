"""The `groundplanner` command line: a thin click group.

Each command lives in groundplanner/commands/<name>.py and exposes a click command called
``command``. The group finds them by file name and imports a command's module only when that
command runs (its heavy libraries with it), so `groundplanner --help` and `--version` start in a
fraction of a second; the list in --help comes from each module's docstring. Errors map to exit
codes: 1 infeasible / NO-GO, 2 bad input, 3 link failure, 4 internal error (a bug: a one-line
message asking for a report, never a traceback unless -vv).
"""

from __future__ import annotations

import ast
import importlib
import logging
import os
import pkgutil
import sys
from pathlib import Path

import click

from . import __version__, commands
from .errors import GroundPlannerError

EXIT_INTERNAL = 4
#: stdout closed by its reader (`| head`): 128 + SIGPIPE, as a program killed by the signal exits
EXIT_BROKEN_PIPE = 141
_COMMANDS_DIR = Path(commands.__file__).parent


def _command_modules() -> dict[str, str]:
    """command name -> module name, from the files in groundplanner/commands (nothing imported)."""
    return {m.name.replace("_", "-"): m.name for m in pkgutil.iter_modules([str(_COMMANDS_DIR)])
            if not m.name.startswith("_")}


def _short_help(module: str) -> str:
    """First sentence of a command module's docstring, without the "`groundplanner x`: " prefix."""
    try:
        doc = ast.get_docstring(ast.parse((_COMMANDS_DIR / f"{module}.py").read_text(encoding="utf-8"))) or ""
    except (OSError, SyntaxError):
        return ""
    line = doc.strip().splitlines()[0] if doc.strip() else ""
    if line.startswith("`") and "`:" in line:
        line = line.split("`:", 1)[1].strip()
    return line.rstrip(".")


def _stdout_reader_gone() -> bool:
    """True when stdout is a pipe whose reading end is closed (poll reports POLLERR on it)."""
    import select

    try:
        fd = sys.stdout.fileno()
        po = select.poll()
        po.register(fd, select.POLLOUT)
        return any(ev & select.POLLERR for _, ev in po.poll(0))
    except (OSError, ValueError, AttributeError):
        return False


class _Group(click.Group):
    def list_commands(self, ctx):
        return sorted(set(super().list_commands(ctx)) | set(_command_modules()))

    def get_command(self, ctx, name):
        cmd = super().get_command(ctx, name)
        if cmd is not None:
            return cmd
        module = _command_modules().get(name)
        if module is None:
            return None
        cmd = importlib.import_module(f"{commands.__name__}.{module}").command
        self.add_command(cmd, name)
        return cmd

    def format_commands(self, ctx, formatter):
        mods = _command_modules()
        rows = [(name, _short_help(mods[name]) if name in mods else (self.commands[name].get_short_help_str()))
                for name in self.list_commands(ctx)]
        if rows:
            with formatter.section("Commands"):
                formatter.write_dl(rows)

    def invoke(self, ctx):
        try:
            return super().invoke(ctx)
        except GroundPlannerError as err:
            click.echo(f"error: {err}", err=True)
            sys.exit(err.exit_code)
        except (click.exceptions.Exit, click.ClickException, click.Abort, KeyboardInterrupt, SystemExit):
            raise
        except BrokenPipeError:
            # the reader of our stdout went away (`groundplanner ... | head`): not a bug. Only when
            # stdout itself is the broken pipe; another one (a link's socket) is handled below
            if _stdout_reader_gone():
                devnull = os.open(os.devnull, os.O_WRONLY)
                os.dup2(devnull, sys.stdout.fileno())   # no second error when Python flushes at exit
                sys.exit(EXIT_BROKEN_PIPE)
            return self._internal_error(BrokenPipeError("a pipe other than stdout closed"))
        except RecursionError:
            click.echo("error: an input is nested too deeply to read (is it a real mission, order "
                       "or report file?)", err=True)
            sys.exit(2)
        except Exception as err:   # noqa: BLE001 - a bug: one line, exit 4, traceback with -vv
            self._internal_error(err)

    @staticmethod
    def _internal_error(err: BaseException) -> None:
        logging.getLogger(__name__).debug("internal error", exc_info=True)
        what = str(err).splitlines()[0][:200] if str(err) else ""
        click.echo(f"internal error: {type(err).__name__}{': ' + what if what else ''}. This is a "
                   "bug in groundplanner: please report it with the command you ran (add -vv for "
                   "the traceback).", err=True)
        sys.exit(EXIT_INTERNAL)


@click.group(cls=_Group, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="groundplanner")
@click.option("-v", "--verbose", count=True, help="More log output (-vv for debug).")
@click.option("-q", "--quiet", is_flag=True, help="No progress or log messages on stderr; results, errors and the verdict's own warnings (what a GO rests on) are still printed.")
def main(verbose: int, quiet: bool) -> None:
    """Energy-aware MAVLink mission planning for delivery drones.

    \b
    Example:
      groundplanner plan                      # plan the bundled default, write ./groundplanner-out/
      groundplanner plan --mission wu2025-corridor --planner corridor
      groundplanner check groundplanner-out/mission.waypoints --mission li2022-urban
    """
    level = logging.ERROR if quiet else (logging.WARNING, logging.INFO, logging.DEBUG)[min(verbose, 2)]
    logging.basicConfig(level=level, format="%(levelname)s: %(message)s", force=True)


