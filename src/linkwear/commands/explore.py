"""``linkwear explore``: design a leg or a walker live in the browser (see :mod:`linkwear.explore`)."""

from __future__ import annotations

from pathlib import Path

from ..errors import InvalidInputError
from .common import add_design_options, design_lengths, names_walker

INSTALL_HINT = "pip install 'bokeh>=3.4,<4' (in a clone of linkwear: pip install '.[explore]')"
"""How to get Bokeh: the requirement of the ``explore`` extra in pyproject.toml."""

HELP = "change a design's lengths in the browser and watch its foot path, forces and wear live"


def register(sub):
    p = sub.add_parser("explore", help=HELP, description=HELP + " (a local web app; docs/explore.md)")
    add_design_options(p)
    p.add_argument("--walker", action="store_true", help="read MECHANISM as a walker name or file")
    p.add_argument("--speed", type=float, default=None, metavar="REV_S", help="starting crank speed [rev/s]")
    p.add_argument("--load", type=float, default=20.0, metavar="N", help="starting stance load [N] (default: 20)")
    p.add_argument("--angles", type=int, default=None, metavar="N", help="crank angles (default: 361; walker 360)")
    p.add_argument("--host", default="127.0.0.1", help="address to listen on (default: 127.0.0.1, this machine only)")
    p.add_argument("--port", type=int, default=0, metavar="P", help="port (default: 0, a free one)")
    p.add_argument(
        "--dense",
        action="store_true",
        help="stay on the dense path (default: dense first, then the fast path once it has compiled in the background)",
    )
    p.add_argument("--no-browser", action="store_true", help="do not open a browser; print the address only")
    p.epilog = "MECHANISM may also be a results folder of 'linkwear optimize' or 'reproduce': its Pareto front."
    p.set_defaults(func=cmd_explore)


def _check(args):
    if not 0 <= args.port <= 65535:
        raise InvalidInputError(f"The '--port' option must be an integer in [0, 65535]; got {args.port!r}.")
    if args.angles is not None and args.angles < 8:
        raise InvalidInputError(f"The '--angles' option must be an integer >= 8; got {args.angles!r}.")


def prepare(args):
    """``(subject, start design, front or None, baseline design or None)`` from the command's arguments."""
    from ..explore.model import Subject
    from ..explore.results import read_front
    from ..mechanism import load_mechanism
    from ..walker import load_walker

    _check(args)
    front = None
    source = args.mechanism
    if Path(source).is_dir():
        front = read_front(source)
        if not front.subject:
            raise InvalidInputError(f"{source}: its summary.json names no mechanism or walker.")
        source = front.subject
    walker = front.walker if front is not None else names_walker(source, args.walker)
    if walker:
        subject = Subject(walker=load_walker(source), angles=args.angles)
    else:
        subject = Subject(load_mechanism(source), angles=args.angles)
    return (subject, *_designs(subject, args, front))


def _designs(subject, args, front):
    speed = args.speed if args.speed is not None else (front.speed_rev_s if front is not None else None)
    load = front.load_N if front is not None and front.load_N is not None and args.load == 20.0 else args.load
    assembly = args.assembly or (front.assembly if front is not None and subject.kind == "leg" else None)
    baseline = None
    if front is not None and front.baseline_mm:
        lengths = subject.mechanism.lengths({k: float(v) for k, v in front.baseline_mm.items()})
        baseline = subject.start(lengths, assembly=assembly, speed_rev_s=speed, load_N=load)
    given = bool(args.design or args.set)
    lengths = design_lengths(subject.mechanism, args) if given or subject.kind == "leg" else None
    start = baseline if baseline is not None and not given else None
    start = start or subject.start(lengths, assembly=assembly, speed_rev_s=speed, load_N=load)
    return start, front, baseline


def _check_bokeh():
    try:
        import bokeh  # noqa: F401
    except ImportError:
        message = f"linkwear explore needs the optional package bokeh; install it with: {INSTALL_HINT}"
        raise InvalidInputError(message) from None


def cmd_explore(args) -> int:
    _check_bokeh()
    subject, start, front, baseline = prepare(args)
    from ..explore.server import serve

    return serve(
        subject,
        start,
        front=front,
        baseline=baseline,
        host=args.host,
        port=args.port,
        open_browser=not args.no_browser,
        warm=not args.dense,
    )
