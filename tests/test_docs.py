"""The documentation's own checks that `make docs` (mkdocs --strict) cannot make: the README's
links, which GitHub follows and the site never sees, and the CLI reference, which must cover
every subcommand the parser has."""

import importlib.util
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _hook():
    spec = importlib.util.spec_from_file_location("cli_reference",
                                                  ROOT / "docs" / "hooks" / "cli_reference.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_readme_links_resolve_and_it_names_the_setup_commands():
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    targets = re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", text)
    local = [t for t in targets if "://" not in t]
    assert local, "the README links to the documentation pages"
    missing = [t for t in local if not (ROOT / t).exists()]
    assert not missing, f"README links to missing files: {missing}"
    for command in ("make paper", "make test", "make docs"):
        assert command in text


def test_cli_reference_covers_every_subcommand_and_option():
    import argparse

    from hopperlab.cli.main import make_parser

    parser = make_parser()
    page = _hook().render(parser)
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    for name, subparser in sub.choices.items():
        assert f"## `hopperlab {name}` {{ #{name} }}" in page
        for action in subparser._actions:
            for flag in action.option_strings:
                if flag not in ("-h", "--help"):  # a flag first in its cell, or after its alias
                    assert f"`{flag}" in page or f", {flag}" in page, (name, flag)


def test_cli_reference_replaces_its_marker_only():
    hook = _hook()
    page = "# Command line\n\n" + hook.MARKER + "\n"
    rendered = hook.on_page_markdown(page, None, None, None)
    assert hook.MARKER not in rendered and rendered.startswith("# Command line")
    assert hook.on_page_markdown("# Other\n", None, None, None) == "# Other\n"


def test_every_test_a_page_cites_exists():
    """The validation, performance and other pages name the test that pins each number as
    ``test_file.py::test_name``: each must be a test function of that file."""
    pages = sorted((ROOT / "docs").rglob("*.md"))
    cited = {(f, name) for page in pages
             for f, name in re.findall(r"(test_[a-z_0-9]+\.py)::([A-Za-z_0-9]+)",
                                       page.read_text(encoding="utf-8"))}
    assert len(cited) > 50
    missing = []
    for f, name in sorted(cited):
        path = ROOT / "tests" / f
        if not path.exists() or not re.search(rf"^def {name}\(", path.read_text(encoding="utf-8"), re.M):
            missing.append(f"{f}::{name}")
    assert not missing, f"pages cite tests that do not exist: {missing}"
