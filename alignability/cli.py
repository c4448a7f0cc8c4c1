"""The ``alignability`` command line: solve MDPs exactly, check, list and count MDP reductions, audit Theorems 1-2.

MDP files are JSON in the format of ``FiniteMDP.to_dict`` (see ``alignability/data/`` for examples).
Every command prints a readable table, or JSON with ``--json``. Bad input prints one line and exits
with status 2 (a bad option value too: see :func:`at_least`); ``check`` exits with 1 when the maps are
not a reduction; Ctrl-C prints one line and exits with 130. Every sub-command's options are parsed here;
``audit`` runs :func:`alignability.audit.run_audit`.
"""

from __future__ import annotations

import argparse
import itertools
import json
import re
import sys
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any, NoReturn

from .audit import print_report, run_audit
from .certificate import Range
from .generators import figure2, joint_example
from .maps import InvalidReduction, Reduction
from .mdp import FiniteMDP, InvalidMDP, dump, load, write_text_atomically
from .rationals import approximate, fraction_to_json, short_str, shown
from .reductions import (
    alignable,
    check_reduction,
    count_joint_reductions,
    count_permutations,
    count_reductions,
    joint_reductions,
    permutations,
    reductions,
)
from .solve import optimal_actions, optimal_values, optimality


class CliError(ValueError):
    """A user error the command line reports in one line."""


class Parser(argparse.ArgumentParser):
    """An ArgumentParser whose usage errors are one line on stderr with exit status 2, like every other
    error of the command line (argparse's own prints the usage first). Sub-parsers inherit the class."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def at_least(minimum: int) -> Callable[[str], int]:
    """An argparse ``type``: a plain ASCII integer >= ``minimum`` (``int()`` alone also takes ``'1_000'``
    and full-width digits, and any sign)."""

    def parse(text: str) -> int:
        if not re.fullmatch("[+-]?[0-9]{1,18}", text):
            raise argparse.ArgumentTypeError(f"expected a whole number >= {minimum}, got {text!r:.40}")
        if int(text) < minimum:
            raise argparse.ArgumentTypeError(f"must be >= {minimum}, got {int(text)}")
        return int(text)

    return parse


# -- formatting ----------------------------------------------------------------------------------


def _table(header: Sequence[str], rows: Iterable[Sequence[Any]]) -> str:
    rows = [[str(c) for c in r] for r in rows]
    widths = [max(len(h), *(len(r[i]) for r in rows)) if rows else len(h) for i, h in enumerate(header)]
    lines = ["  ".join(h.ljust(w) for h, w in zip(header, widths)).rstrip()]
    lines += ["  ".join(c.ljust(w) for c, w in zip(r, widths)).rstrip() for r in rows]
    return "\n".join(lines)


def _describe(m: FiniteMDP, name: str) -> str:
    return f"{name} ({m.n_states} states, {m.n_actions} actions)"


def _reduction_rows(mx: FiniteMDP, my: FiniteMDP, found: Iterable[Reduction]) -> tuple[list[str], list[list[str]]]:
    header = [
        "#",
        f"phi ({' '.join(mx.state_label(s) for s in range(mx.n_states))})",
        f"psi ({' '.join(mx.action_label(a) for a in range(mx.n_actions))})",
    ]
    rows = [
        [str(i), " ".join(my.state_label(t) for t in r.phi), " ".join(my.action_label(b) for b in r.psi)]
        for i, r in enumerate(found, 1)
    ]
    return header, rows


def _as_json(r: Reduction) -> dict[str, list[int]]:
    return {"phi": list(r.phi), "psi": list(r.psi)}


def _emit(args: argparse.Namespace, data: Any, text: str) -> None:
    print(json.dumps(data, indent=1) if args.json else text)


# -- input ---------------------------------------------------------------------------------------


def _load(path: str) -> FiniteMDP:
    return load(path)


def _parse_map(text: str, labels: Sequence[str], size: int, field: str, what: str) -> list[int]:
    """``"0,0,1,2"`` or ``"a,a,b,c"`` (labels of M_y), one entry per state/action of M_x."""
    tokens = [t.strip() for t in text.replace(" ", ",").split(",") if t.strip()]
    if len(tokens) != size:
        raise CliError(f"{field}: has {len(tokens)} entries but M_x has {size} {what}s; give one per {what}")
    out = []
    for i, tok in enumerate(tokens):
        if tok in labels:
            out.append(labels.index(tok))
        elif re.fullmatch("-?[0-9]{1,18}", tok):
            out.append(int(tok))
        else:
            names = ", ".join(labels)
            names = names if len(names) <= 80 else names[:77] + "..."  # a 10^6-action MDP has 10^6 names
            raise CliError(
                f"{field}[{i}]: {shown(tok)} is neither an index nor "
                f"{'an' if what == 'action' else 'a'} {what} name of M_y ({names})"
            )
    return out


# -- commands ------------------------------------------------------------------------------------


def cmd_solve(args: argparse.Namespace) -> int:
    m = _load(args.file)
    v, opt, o = optimal_values(m), optimal_actions(m), optimality(m)
    rows = [
        [
            m.state_label(s),
            short_str(v[s]),
            approximate(v[s]),
            " ".join(m.action_label(a) for a in range(m.n_actions) if opt[s, a]),
            " ".join(m.action_label(a) for a in range(m.n_actions) if o[s, a]) or "-",
        ]
        for s in range(m.n_states)
    ]
    text = f"{_describe(m, args.file)}, gamma = {short_str(m.gamma)}\n" + _table(
        ["state", "V*", "(float)", "optimal actions", "O_M = 1 for"], rows
    )
    data = {
        "values": [fraction_to_json(x) for x in v],
        "optimal_actions": opt.tolist(),
        "optimality": o.tolist(),
    }
    _emit(args, data, text)
    return 0


def cmd_check(args: argparse.Namespace) -> int:
    mx, my = _load(args.x), _load(args.y)
    state_labels = [my.state_label(t) for t in range(my.n_states)]
    action_labels = [my.action_label(b) for b in range(my.n_actions)]
    phi = _parse_map(args.phi, state_labels, mx.n_states, "--phi", "state")
    psi = _parse_map(args.psi, action_labels, mx.n_actions, "--psi", "action")
    result = check_reduction(mx, my, phi, psi)
    if result:
        text = f"yes: {result} from {args.x} to {args.y}"
    else:
        text = f"no: {len(result.violations)} violation(s) of Definition 1\n" + _table(
            ["condition", "x pair", "y pair", "detail"],
            [
                [
                    v.condition,
                    "-" if v.state_x is None else f"({mx.state_label(v.state_x)}, {mx.action_label(v.action_x)})",
                    f"({'-' if v.state_y is None else my.state_label(v.state_y)}, "
                    f"{'-' if v.action_y is None else my.action_label(v.action_y)})",
                    v.detail.split(": ", 1)[-1],
                ]
                for v in result.violations
            ],
        )
    data = {
        "reduction": bool(result),
        "permutation": result.is_permutation,
        "violations": [
            {k: getattr(v, k) for k in ("condition", "state_x", "action_x", "state_y", "action_y", "detail")}
            for v in result.violations
        ],
    }
    _emit(args, data, text)
    return 0 if result else 1


def _listing(args, mx, my, found, count_fn, what: str, source: str) -> int:
    if args.count:
        n = count_fn()
        _emit(args, {"count": n}, f"{n:,} {what}{'' if n == 1 else 's'} {source}")
        return 0
    listed = list(itertools.islice(found, args.limit)) if args.limit is not None else list(found)
    header, rows = _reduction_rows(mx, my, listed)
    more = " (limit reached)" if args.limit is not None and len(listed) == args.limit else ""
    plural = "" if len(listed) == 1 else "s"
    text = f"{len(listed)} {what}{plural} {source}{more}" + (("\n" + _table(header, rows)) if rows else "")
    _emit(args, {"reductions": [_as_json(r) for r in listed], "limit_reached": bool(more)}, text)
    return 0


def cmd_reductions(args: argparse.Namespace) -> int:
    mx, my = _load(args.x), _load(args.y)
    source = f"from {_describe(mx, args.x)} to {_describe(my, args.y)}"
    if args.permutations:
        return _listing(args, mx, my, permutations(mx, my), lambda: count_permutations(mx, my), "permutation", source)
    return _listing(args, mx, my, reductions(mx, my), lambda: count_reductions(mx, my), "reduction", source)


def cmd_joint(args: argparse.Namespace) -> int:
    if len(args.files) < 2 or len(args.files) % 2:
        raise CliError(f"joint: expected pairs of files X1 Y1 X2 Y2 ..., got {len(args.files)} file(s)")
    pairs = [(_load(x), _load(y)) for x, y in zip(args.files[::2], args.files[1::2])]
    source = f"shared by {len(pairs)} pairs"
    mx, my = pairs[0]
    return _listing(args, mx, my, joint_reductions(pairs), lambda: count_joint_reductions(pairs), "reduction", source)


def cmd_alignable(args: argparse.Namespace) -> int:
    mx, my = _load(args.x), _load(args.y)
    found = alignable(mx, my)
    if found is None:
        _emit(args, {"alignable": False}, f"no: neither {args.x} >= {args.y} nor {args.y} >= {args.x}")
        return 0
    direction, r = found
    src, dst = (mx, my) if direction == "x>=y" else (my, mx)
    header, rows = _reduction_rows(src, dst, [r])
    names = (args.x, args.y) if direction == "x>=y" else (args.y, args.x)
    text = f"yes: {names[0]} >= {names[1]}, witness:\n" + _table(header[1:], [row[1:] for row in rows])
    _emit(args, {"alignable": True, "direction": direction, "witness": _as_json(r)}, text)
    return 0


def cmd_demo(args: argparse.Namespace) -> int:
    mx, my, fig = figure2()
    found = list(reductions(mx, my))
    header, rows = _reduction_rows(mx, my, found)
    marked = [[*row, "<- Figure 2" if r == fig else ""] for row, r in zip(rows, found)]
    pairs = joint_example()
    counts = [count_reductions(x, y) for x, y in pairs]
    shared = list(joint_reductions(pairs))
    jheader, jrows = _reduction_rows(mx, my, shared)
    text = "\n".join(
        [
            "The paper's Figure 2: M_x (states 1-4; blue, red, grey) reduces to M_y (states a, b, c; green, grey).",
            "Blue and red are both optimal in M_x; the reduction merges states 1, 2 into a and blue, red into green.",
            f"All {len(found)} reductions (Definition 1):",
            _table([*header, ""], marked),
            "",
            "Joint alignment (paper, section 3): a second task on the same domains (wait in place: only grey pays)",
            f"has {counts[1]} reductions of its own; task 1 has {counts[0]}. Reductions shared by both tasks:",
            _table(jheader, jrows),
        ]
    )
    data = {
        "figure2": {"reductions": [_as_json(r) for r in found], "paper": _as_json(fig)},
        "joint": {"counts": counts, "shared": [_as_json(r) for r in shared]},
    }
    if args.save is not None:
        args.save.mkdir(parents=True, exist_ok=True)
        files = {"figure2_x": mx, "figure2_y": my, "figure2_wait_x": pairs[1][0], "figure2_wait_y": pairs[1][1]}
        for name, m in files.items():
            dump(m, args.save / f"{name}.json")
        data["saved"] = [str(args.save / f"{name}.json") for name in files]
        text += "\n\nwrote " + ", ".join(data["saved"]) + f" (try: alignability solve {data['saved'][0]})"
    _emit(args, data, text)
    return 0


def cmd_audit(args: argparse.Namespace) -> int:
    expert = (args.expert_max_states or args.max_states, args.expert_max_actions or args.max_actions)
    sweep_range = Range((args.max_states, args.max_actions), expert)
    if args.certificate is not None and (args.certificate.is_dir() or not args.certificate.parent.is_dir()):
        raise CliError(f"--certificate {args.certificate}: name a file in an existing folder")
    try:
        data = run_audit(
            sweep_range,
            census_states=args.census_states,
            census_actions=args.census_actions,
            keep=args.keep,
            jobs=args.jobs,
            state=args.state,
            progress=not (args.json or args.no_progress) and sys.stderr.isatty(),
        )
    except KeyboardInterrupt:
        if args.state is None:
            raise
        print(
            f"alignability: interrupted; the finished units are in {args.state}: run again to resume", file=sys.stderr
        )
        return 130
    if args.certificate is not None:
        try:
            write_text_atomically(args.certificate, json.dumps(data["certificate"], indent=1) + "\n")
        except OSError as error:
            raise CliError(f"--certificate {args.certificate}: not written ({error.strerror})") from None
    if args.json:
        json.dump(data, sys.stdout, indent=1)
        print()
    else:
        print_report(data, sys.stdout)
    return 0


# -- parser --------------------------------------------------------------------------------------


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(
        prog="alignability",
        description="Exact MDP alignability (Kim et al., ICML 2020, section 'Alignable MDPs'): optimal values, "
        "the optimality function O_M, and MDP reductions (phi, psi) between finite deterministic MDPs "
        "given as JSON files. Try: alignability demo",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    def command(name: str, func, help_text: str) -> argparse.ArgumentParser:
        p = sub.add_parser(name, help=help_text, description=help_text)
        p.add_argument("--json", action="store_true", help="print JSON instead of a table")
        p.set_defaults(func=func)
        return p

    p = command("solve", cmd_solve, "exact optimal values V*, optimal actions and O_M of one MDP")
    p.add_argument("file", help="MDP JSON file")
    p = command("check", cmd_check, "is (phi, psi) a reduction from X to Y? lists every failed condition (exit 1)")
    p.add_argument("x", help="MDP JSON file of M_x")
    p.add_argument("y", help="MDP JSON file of M_y")
    p.add_argument("--phi", required=True, help="state map, one entry per state of M_x: indices or names, e.g. a,a,b,c")
    p.add_argument("--psi", required=True, help="action map, one entry per action of M_x, e.g. green,green,grey")
    for name, func, help_text in (
        ("reductions", cmd_reductions, "list (or count) every reduction from X to Y"),
        ("joint", cmd_joint, "reductions shared by several pairs X1 Y1 X2 Y2 ... (one search)"),
    ):
        p = command(name, func, help_text)
        if name == "reductions":
            p.add_argument("x", help="MDP JSON file of M_x")
            p.add_argument("y", help="MDP JSON file of M_y")
            p.add_argument("--permutations", action="store_true", help="only bijective reductions")
        else:
            p.add_argument("files", nargs="+", metavar="FILE", help="MDP JSON files, in pairs X Y")
        p.add_argument("--count", action="store_true", help="print the number only (counts without listing)")
        p.add_argument("--limit", type=at_least(0), metavar="N", help="list at most N")
    p = command("alignable", cmd_alignable, "are X and Y alignable (X >= Y or Y >= X)? prints a witness")
    p.add_argument("x", help="MDP JSON file")
    p.add_argument("y", help="MDP JSON file")
    p = command("demo", cmd_demo, "the reductions of the paper's Figure 2 and a joint-alignment example")
    p.add_argument(
        "--save",
        type=Path,
        metavar="DIR",
        help="also write the example's MDPs (Figure 2's pair and the second task's) as JSON files to DIR",
    )
    p = sub.add_parser(
        "audit",
        help="check Theorems 1-2 exhaustively on all small MDP pairs",
        description=(
            "Sweep every deterministic MDP pair up to the given sizes (one MDP per optimality structure, which "
            "are the same classes for every reward set with two values and every gamma; point-mass start) through "
            "Theorems 1 and 2: per statement (the paper's, the weakened one, and the weakened one with one "
            "hypothesis dropped) print how many cases met the hypotheses, how many conclusions held, and "
            "counterexamples; test whether the paper's Assumption 1 admits any MDP; re-check the stored minimal "
            "counterexamples. Exact throughout. Larger ranges: --jobs N processes, --state DIR to resume, "
            "--certificate FILE for the counts as data."
        ),
    )
    p.add_argument(
        "--max-states", type=at_least(1), default=2, help="largest number of states of the self MDPs (default 2)"
    )
    p.add_argument(
        "--max-actions", type=at_least(1), default=2, help="largest number of actions of the self MDPs (default 2)"
    )
    p.add_argument(
        "--expert-max-states", type=at_least(1), help="largest number of states of the expert MDPs (default: as self)"
    )
    p.add_argument(
        "--expert-max-actions", type=at_least(1), help="largest number of actions of the expert MDPs (default: as self)"
    )
    p.add_argument("--census-states", type=at_least(1), default=3, help="largest state count for the Assumption 1 test")
    p.add_argument(
        "--census-actions", type=at_least(1), default=2, help="largest action count for the Assumption 1 test"
    )
    p.add_argument("--keep", type=at_least(0), default=1, help="counterexamples kept per statement (default 1)")
    p.add_argument("--jobs", type=at_least(1), default=1, help="processes sweeping in parallel (default 1)")
    p.add_argument(
        "--state",
        type=Path,
        metavar="DIR",
        help="save each finished unit (one expert MDP) to DIR, and continue a sweep DIR holds (resumable)",
    )
    p.add_argument("--certificate", type=Path, metavar="FILE", help="also write the sweep's certificate (JSON) to FILE")
    p.add_argument("--json", action="store_true", help="print the results as JSON instead of text")
    p.add_argument("--no-progress", action="store_true", help="hide the progress bar (shown on a terminal)")
    p.set_defaults(func=cmd_audit)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the command line on ``argv``; the exit status: 0 done, 1 ``check`` found no reduction, 2 bad
    input, 130 interrupted (Ctrl-C)."""
    try:
        return _run(argv)
    except KeyboardInterrupt:  # the commands write no file and print only once done
        print("alignability: interrupted; nothing was printed or saved", file=sys.stderr)
        return 130


def _run(argv: list[str] | None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as done:  # --help, or a usage error already printed in one line
        return int(done.code or 0)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except (InvalidMDP, InvalidReduction, CliError) as err:
        print(f"alignability: error: {err}", file=sys.stderr)
        return 2
    except ValueError as err:  # size mismatches between pairs and similar user errors
        print(f"alignability: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
