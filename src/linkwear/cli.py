"""The command line: ``linkwear evaluate | mechanisms | ...`` (see :mod:`linkwear.commands`); one-line errors."""

from __future__ import annotations

import argparse
import importlib
import json
import os
import shlex
import sys

from . import __version__, commands
from .commands.common import add_design_options, add_settings_options, design_lengths, flag_message, settings_from
from .errors import AssemblyError, InvalidInputError, LinkwearError
from .evaluate import METHODS, check_memory, evaluate
from .mechanism import builtin_names, load_mechanism
from .records import evaluation_record
from .report.tables import evaluation_text, text_table

EXIT_OK, EXIT_NOT_ASSEMBLED, EXIT_BAD_INPUT, EXIT_INTERRUPTED = 0, 1, 2, 130


class _Parser(argparse.ArgumentParser):
    """An argument parser whose errors are a single line naming the command."""

    def error(self, message):
        # main() prints "linkwear: error: " before the message, so the program name is not repeated here
        raise InvalidInputError(f"{message} (see '{self.prog} --help')")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="linkwear", description="Durability-aware design of planar walking linkages.")
    parser.add_argument("--version", action="version", version=f"linkwear {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    p = sub.add_parser("evaluate", help="gait, pin forces, crank torque and wear of one design")
    add_design_options(p)
    add_settings_options(p)
    p.add_argument(
        "--method",
        choices=METHODS,
        default="dense",
        help="dense: the reference solve, with cond(Phi_q^T) (default); fast: the compiled path",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object instead of tables")
    p.set_defaults(func=cmd_evaluate)

    p = sub.add_parser("mechanisms", help="list the built-in mechanisms")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(func=cmd_mechanisms)

    for module in commands.MODULES:
        importlib.import_module(f"linkwear.commands.{module}").register(sub)
    return parser


def cmd_evaluate(args) -> int:
    mech = load_mechanism(args.mechanism)
    lengths = design_lengths(mech, args)
    settings = settings_from(args, method=args.method)
    check_memory(mech, mech.assembly(args.assembly).name, 1, settings.angles, settings.method, True, "lower '--angles'")
    ev = evaluate(mech, lengths, assembly=args.assembly, settings=settings)
    record = evaluation_record(ev)
    print(json.dumps(record, indent=2, allow_nan=False) if args.json else evaluation_text(record))
    if not record["assembles"]:
        if not args.json:
            print(f"linkwear evaluate: the design does not assemble in mode {ev.assembly!r}.", file=sys.stderr)
        return EXIT_NOT_ASSEMBLED
    return EXIT_OK


def cmd_mechanisms(args) -> int:
    rows = []
    for name in builtin_names():
        mech = load_mechanism(name)
        rows.append(
            {
                "name": name,
                "title": mech.title,
                "source": mech.source,
                "lengths_mm": dict(zip(mech.length_names, mech.default_lengths_mm, strict=True)),
                "assemblies": {a.name: a.description for a in mech.assemblies.values()},
                "default_assembly": mech.default_assembly,
            }
        )
    if args.json:
        print(json.dumps(rows, indent=2, allow_nan=False))
        return EXIT_OK
    for row in rows:
        print(f"{row['name']}: {row['title']}")
        print(f"  source: {row['source']}")
        print("  lengths [mm]: " + "  ".join(f"{k}={v:g}" for k, v in row["lengths_mm"].items()))
        modes = [[n + (" (default)" if n == row["default_assembly"] else ""), d] for n, d in row["assemblies"].items()]
        print("  " + text_table(["assembly mode", "description"], modes, align="ll").replace("\n", "\n  "))
        print()
    return EXIT_OK


RESUMABLE = ("optimize", "sensitivity", "tolerance", "reproduce")
"""The study commands, which continue an interrupted run with --resume."""


def interrupted(argv) -> str:
    """The interrupt message: for a study, the exact command that resumes it (``--force`` dropped)."""
    argv = [str(a) for a in argv]
    if not any(a in RESUMABLE for a in argv[:1]):
        return "interrupted"
    args = [a for a in argv if a != "--force"] + ([] if "--resume" in argv else ["--resume"])
    return f"interrupted; resume with: {shlex.join(['linkwear', *args])}"


def use_agg_backend():
    """Select matplotlib's non-interactive Agg backend: the command only writes files (never at import).

    If matplotlib is not imported yet, this only sets ``MPLBACKEND``, which it reads when it is: a command that
    draws nothing does not pay for importing it.
    """
    if "matplotlib" in sys.modules:
        sys.modules["matplotlib"].use("Agg")
    else:
        os.environ["MPLBACKEND"] = "Agg"


def main(argv=None) -> int:
    """Entry point of the ``linkwear`` console script; returns the exit status."""
    try:
        use_agg_backend()
        args = build_parser().parse_args(argv)
        return args.func(args)
    except AssemblyError as exc:
        print(f"linkwear: {exc}", file=sys.stderr)
        return EXIT_NOT_ASSEMBLED
    except LinkwearError as exc:
        words = sys.argv[1:] if argv is None else list(argv)
        print(f"linkwear: error: {flag_message(exc, str(words[0]) if words else None)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print(f"linkwear: {interrupted(sys.argv[1:] if argv is None else argv)}", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:  # e.g. `linkwear evaluate | head`: the reader left; say nothing more
        sys.stderr.close()
        return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
