"""MkDocs hook: the command-line reference, rendered from hopperlab's own argument parser.

`docs/cli.md` holds the marker below; at build time it is replaced by one section per
subcommand of `hopperlab.cli.main.make_parser()` (its one-line help, usage and every argument), so
a new subcommand or option appears on the page without editing it.
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

MARKER = "<!-- cli-reference -->"
WIDTH = 88  # usage lines wrap here, whatever the terminal of the build


def _formatter(parser: argparse.ArgumentParser) -> argparse.HelpFormatter:
    return parser.formatter_class(prog=parser.prog, width=WIDTH)


def _escape(text: str) -> str:
    """Plain text for a Markdown table cell: no emphasis, links, HTML or cell breaks."""
    text = " ".join(text.split())
    text = text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")
    return re.sub(r"([\\`*_\[\]|#])", r"\\\1", text)


def _help(parser: argparse.ArgumentParser, action: argparse.Action) -> str:
    text = _formatter(parser)._expand_help(action) if action.help else ""
    default = action.default
    if (action.option_strings and action.nargs != 0 and default not in (None, argparse.SUPPRESS)
            and "default" not in text):
        text = f"{text} (default {default})" if text else f"default {default}"
    if action.choices is not None and action.metavar is not None:  # else the usage shows them
        choices = ", ".join(str(c) for c in action.choices)
        if choices not in text:
            text = f"{text} (one of: {choices})" if text else f"one of: {choices}"
    return text


def _invocation(parser: argparse.ArgumentParser, action: argparse.Action) -> str:
    if not action.option_strings:
        return action.metavar or action.dest
    formatter = _formatter(parser)
    if action.nargs == 0:
        return ", ".join(action.option_strings)
    args = formatter._format_args(action, formatter._get_default_metavar_for_optional(action))
    return ", ".join(f"{flag} {args}" for flag in action.option_strings)


def _arguments(parser: argparse.ArgumentParser, with_help: bool = True) -> list[str]:
    rows = []
    for action in parser._actions:
        if action.help == argparse.SUPPRESS or isinstance(action, argparse._SubParsersAction):
            continue
        if isinstance(action, argparse._HelpAction) and not with_help:
            continue
        required = "**required**: " if action.required and action.option_strings else ""
        rows.append(f"| `{_invocation(parser, action)}` | {required}"
                    f"{_escape(_help(parser, action))} |")
    if not rows:
        return []
    return ["| argument | meaning |", "|---|---|", *rows, ""]


def _usage(parser: argparse.ArgumentParser) -> list[str]:
    formatter = _formatter(parser)
    formatter.add_usage(parser.usage, parser._actions, parser._mutually_exclusive_groups, "")
    usage = formatter.format_help().strip()
    return ["```text", usage, "```", ""]


def _subcommands(parser: argparse.ArgumentParser):
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            helps = {a.dest: a.help for a in action._choices_actions}
            for name, sub in action.choices.items():
                yield name, helps.get(name) or "", sub


def render(parser: argparse.ArgumentParser | None = None) -> str:
    """The reference as Markdown: the program, then each subcommand in the parser's order."""
    if parser is None:
        from hopperlab.cli.main import make_parser

        parser = make_parser()
    subcommands = list(_subcommands(parser))
    lines = ["## Commands", ""]
    if parser.description:
        lines += [f"`{parser.prog}`: {_escape(parser.description)}", ""]
    lines += ["| command | what it does |", "|---|---|"]
    lines += [f"| [`{name}`](#{name}) | {_escape(summary)} |" for name, summary, _ in subcommands]
    lines += [""]
    lines += _usage(parser) + _arguments(parser)
    for name, summary, sub in subcommands:
        lines += [f"## `{parser.prog} {name}` {{ #{name} }}", ""]
        if summary:
            lines += [_escape(summary[0].upper() + summary[1:]) + ".", ""]
        if sub.description:
            lines += [_escape(sub.description), ""]
        lines += _usage(sub) + _arguments(sub, with_help=False)
        if sub.epilog:
            lines += [_escape(sub.epilog), ""]
    return "\n".join(lines)


def on_config(config):
    """Import hopperlab from this repository's src/, as mkdocstrings does (`paths: [src]`)."""
    src = str(Path(config.config_file_path).resolve().parent / "src")
    if src not in sys.path:
        sys.path.insert(0, src)
    return config


def on_page_markdown(markdown: str, page, config, files) -> str:
    if MARKER not in markdown:
        return markdown
    return markdown.replace(MARKER, render())
