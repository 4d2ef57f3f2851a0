"""The ``dexskill`` Typer application.

Exit codes: 0 success; 1 the computation ran but found no solution (an
infeasible grasp); 2 bad input (a one-line message on stderr names the field).
"""

from __future__ import annotations

import sys

import typer

from dexskill.cli.acquire import acquire
from dexskill.cli.glove import glove_app
from dexskill.cli.grasp import grasp_app
from dexskill.cli.output import err
from dexskill.cli.pen import pen
from dexskill.cli.rotate import rotate
from dexskill.cli.sim import sim_app
from dexskill.core.errors import DexskillError

app = typer.Typer(
    name="dexskill",
    help="Dexterous multi-fingered manipulation: grasp mechanics and skills.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
app.command(name="pen")(pen)
app.command(name="rotate")(rotate)
app.add_typer(grasp_app, name="grasp")
app.add_typer(sim_app, name="sim")
app.add_typer(glove_app, name="glove")
app.command(name="acquire")(acquire)


def main() -> None:
    """Entry point: user errors become one line on stderr and exit code 2."""
    try:
        code = app(standalone_mode=False)
    except DexskillError as exc:
        err.print(f"error: {exc}", markup=False, highlight=False, soft_wrap=True)
        sys.exit(2)
    except typer.Exit as exc:
        sys.exit(exc.exit_code)
    except typer.Abort:
        err.print("aborted", markup=False)
        sys.exit(130)
    except typer.TyperException as exc:  # a usage error (bad option) carries its own exit code
        show = getattr(exc, "show", None)
        if callable(show):
            show()
        else:
            err.print(f"error: {exc}", markup=False)
        sys.exit(getattr(exc, "exit_code", 2))
    sys.exit(code if isinstance(code, int) else 0)
