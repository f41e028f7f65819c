"""The documentation's links and commands point at things that exist.

Checks, for ``README.md`` and every ``docs/*.md``:

* every relative Markdown link ``[text](target)``, image ``![alt](target)``,
  reference definition ``[label]: target`` and HTML ``<img src="target">``
  outside fenced code blocks resolves to an existing file or folder, relative
  to the Markdown file (``#fragment`` stripped; ``http(s):``, ``mailto:`` and
  other URLs, and pure ``#anchor`` links, are not checked);
* every command in a fenced ``bash`` / ``sh`` / ``shell`` block (comments and
  line continuations handled, split at ``&&``, ``||``, ``;``, ``|``, ``&``)
  whose first word is ``make`` names targets the Makefile defines, and whose
  first word is ``weave`` (or a path ending in ``/weave``) names a subcommand
  of the installed ``weave`` CLI (asked with ``weave --help``, so plugin
  commands of the ``weave.commands`` entry-point group count). Other commands
  (``python``, ``prefect``, ``pip``, ...) are not checked.

A failure names the file, the line and the bad link or command.
"""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from urllib.parse import unquote

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
DOCS = sorted((ROOT / "docs").glob("*.md"))
PAGES = [README, *DOCS]

FENCE = re.compile(r"^\s*(`{3,}|~{3,})\s*([\w+-]*)")
INLINE_CODE = re.compile(r"(`+)(?:(?!\1).)+?\1")
LINK = re.compile(r"!?\[(?:[^\[\]]|\[[^\[\]]*\])*\]\(\s*<?([^)\s>]+)>?(?:\s+(?:\"[^\"]*\"|'[^']*'))?\s*\)")
REF_DEF = re.compile(r"^\s{0,3}\[[^\]]+\]:\s*<?(\S+?)>?(?:\s+.*)?$")
IMG_SRC = re.compile(r"<img\b[^>]*?\bsrc\s*=\s*[\"']([^\"']+)[\"']", re.IGNORECASE)
URL = re.compile(r"^[A-Za-z][A-Za-z0-9+.-]*:")
SHELL_LANGS = {"bash", "sh", "shell", "console"}
SEPARATORS = {"&&", "||", ";", "|", "&", ";;", "|&"}
MAKE_RULE = re.compile(r"^([A-Za-z0-9_][A-Za-z0-9_.%/-]*(?:[ \t]+[A-Za-z0-9_][A-Za-z0-9_.%/-]*)*)[ \t]*::?(?!=)")
ANSI = re.compile(r"\x1b\[[0-9;?]*[A-Za-z]")


@dataclass(frozen=True)
class Line:
    """One line of a Markdown file, outside or inside a fenced block."""

    number: int
    text: str
    fence_lang: str | None  # None outside a fenced block; the info string's language ("" if none) inside


def scan(text: str) -> list[Line]:
    """The lines of ``text``, each tagged with the language of the fenced block it is in (None: prose)."""
    out: list[Line] = []
    fence: str | None = None
    lang = ""
    for i, raw in enumerate(text.splitlines(), start=1):
        m = FENCE.match(raw)
        if fence is None and m:
            fence, lang = m.group(1), m.group(2).lower()
            continue
        if fence is not None and m and m.group(1)[0] == fence[0] and len(m.group(1)) >= len(fence) \
                and not m.group(2):
            fence = None
            continue
        out.append(Line(i, raw, lang if fence is not None else None))
    return out


def link_targets(text: str) -> list[tuple[int, str]]:
    """(line, target) of every link, image, reference definition and ``<img src>`` outside fenced code."""
    found: list[tuple[int, str]] = []
    for line in scan(text):
        if line.fence_lang is not None:
            continue
        prose = INLINE_CODE.sub("", line.text)
        found += [(line.number, m.group(1)) for m in LINK.finditer(prose)]
        found += [(line.number, m.group(1)) for m in IMG_SRC.finditer(prose)]
        m = REF_DEF.match(prose)
        if m:
            found.append((line.number, m.group(1)))
    return found


def broken_links(page: Path, text: str | None = None) -> list[str]:
    """Problems with the relative links of one Markdown file, each naming file, line and target."""
    text = page.read_text(encoding="utf-8") if text is None else text
    problems = []
    for number, target in link_targets(text):
        if URL.match(target) or target.startswith("#"):
            continue
        path = unquote(target.split("#", 1)[0].split("?", 1)[0])
        if not path:
            continue
        resolved = (ROOT / path.lstrip("/")) if path.startswith("/") else (page.parent / path)
        if not resolved.exists():
            problems.append(f"{_rel(page)}:{number}: link target {target!r} does not exist ({_rel(resolved)})")
    return problems


def shell_commands(text: str) -> list[tuple[int, list[str]]]:
    """(line, words) of every simple command in the fenced shell blocks of ``text``."""
    commands: list[tuple[int, list[str]]] = []
    pending, start = "", 0
    for line in scan(text):
        if line.fence_lang not in SHELL_LANGS:
            continue
        body = line.text.rstrip()
        if not pending:
            start = line.number
        if body.endswith("\\") and not _comment_start(body[:-1]):
            pending += body[:-1] + " "
            continue
        full, pending = pending + body, ""
        commands += [(start, words) for words in _split(full)]
    if pending:
        commands += [(start, words) for words in _split(pending)]
    return commands


def _comment_start(s: str) -> bool:
    """Whether ``s`` (one shell line) holds a comment outside quotes."""
    try:
        lex = shlex.shlex(s, posix=True, punctuation_chars=True)
        lex.whitespace_split = True
        lex.commenters = ""
        return any(t.startswith("#") for t in lex)
    except ValueError:
        return False


def _split(line: str) -> list[list[str]]:
    """The simple commands of one (joined) shell line: comment dropped, split at control operators."""
    lex = shlex.shlex(line, posix=True, punctuation_chars=True)
    lex.whitespace_split = True
    try:
        tokens = list(lex)
    except ValueError:  # unbalanced quotes: check what the naive split gives
        tokens = line.split("#", 1)[0].split()
    commands, cur = [], []
    for t in tokens:
        if t in SEPARATORS:
            if cur:
                commands.append(cur)
            cur = []
        else:
            cur.append(t)
    if cur:
        commands.append(cur)
    return commands


@cache
def make_targets() -> frozenset[str]:
    """Targets with a rule in the Makefile (pattern rules and variable-named targets excluded)."""
    targets: set[str] = set()
    for raw in (ROOT / "Makefile").read_text(encoding="utf-8").splitlines():
        if raw.startswith(("\t", "#", ".")):
            continue
        m = MAKE_RULE.match(raw)
        if m:
            targets.update(t for t in m.group(1).split() if "%" not in t)
    return frozenset(targets)


@cache
def weave_commands() -> frozenset[str]:
    """The subcommands ``weave --help`` lists (core commands and ``weave.commands`` plugins)."""
    exe = Path(sys.executable).with_name("weave")
    if not exe.exists():
        pytest.fail(f"the weave CLI is not installed next to {sys.executable} ({exe}); run `make install`")
    env = {**os.environ, "COLUMNS": "200", "NO_COLOR": "1", "TERM": "dumb"}
    res = subprocess.run([str(exe), "--help"], capture_output=True, text=True, env=env, timeout=120)
    assert res.returncode == 0, f"weave --help failed (exit {res.returncode}): {res.stderr.strip()[-500:]}"
    return parse_help(res.stdout)


def parse_help(text: str) -> frozenset[str]:
    """Command names from a CLI help text's "Commands" section (rich panels or plain indented rows)."""
    names: set[str] = set()
    in_commands = False
    for raw in ANSI.sub("", text).splitlines():
        line = raw.strip().strip("│|").rstrip()
        if re.search(r"\bcommands\b", raw, re.IGNORECASE) and not re.match(r"\s*[│|]?\s*\w+\s{2,}", raw):
            in_commands = True
            continue
        if not in_commands:
            continue
        if raw.lstrip().startswith(("╰", "+-", "└")) or (not line.strip() and names):
            in_commands = False
            continue
        m = re.match(r"^\s?([a-z][a-z0-9_-]*)(?:\s{2,}|$)", line)
        if m:
            names.add(m.group(1))
    return frozenset(names)


def bad_commands(page: Path, text: str | None = None, weave: frozenset[str] | None = None) -> list[str]:
    """``make`` targets and ``weave`` subcommands in the page's shell blocks that do not exist."""
    text = page.read_text(encoding="utf-8") if text is None else text
    problems = []
    for number, words in shell_commands(text):
        while words and re.match(r"^[A-Za-z_][A-Za-z0-9_]*=", words[0]):  # VAR=value prefixes
            words = words[1:]
        if not words:
            continue
        first, args = words[0], words[1:]
        if first == "make":
            skip_next = False
            for a in args:
                if skip_next:
                    skip_next = False
                elif a in ("-C", "-f", "--file", "--directory", "-j", "-l", "-o", "-W"):
                    skip_next = a != "-j"  # "-j" may stand alone
                elif a.startswith("-") or "=" in a:
                    continue
                elif a not in make_targets():
                    problems.append(f"{_rel(page)}:{number}: `make {a}`: no such Makefile target "
                                    f"(targets: {', '.join(sorted(make_targets()))})")
        elif first == "weave" or first.endswith("/weave"):
            names = weave_commands() if weave is None else weave
            sub = next((a for a in args if not a.startswith("-")), None)
            if sub is None:
                if not any(a in ("--help", "-h") for a in args):
                    problems.append(f"{_rel(page)}:{number}: `{' '.join(words)}`: no weave subcommand")
            elif sub not in names:
                problems.append(f"{_rel(page)}:{number}: `weave {sub}`: no such weave subcommand "
                                f"(commands: {', '.join(sorted(names))})")
    return problems


def _rel(p: Path) -> str:
    try:
        return str(p.resolve().relative_to(ROOT))
    except ValueError:
        return str(p)


# ------------------------------------------------------------------------------------------ the checks


@pytest.mark.parametrize("page", PAGES, ids=_rel)
def test_relative_links_resolve(page: Path) -> None:
    problems = broken_links(page)
    assert not problems, "\n".join(problems)


@pytest.mark.parametrize("page", PAGES, ids=_rel)
def test_shell_commands_name_existing_targets_and_subcommands(page: Path) -> None:
    problems = bad_commands(page)
    assert not problems, "\n".join(problems)


def test_readme_has_commands_to_check() -> None:
    words = [w for _, w in shell_commands(README.read_text(encoding="utf-8"))]
    assert any(w[0] == "make" for w in words), "README.md has no `make` command in a fenced bash block"


def test_weave_help_lists_core_and_plugin_commands() -> None:
    names = weave_commands()
    assert {"run", "status", "show"} <= names, f"parsed weave commands: {sorted(names)}"
    assert {"render", "report"} <= names, f"plugin commands missing from {sorted(names)}"


# ------------------------------------------------------------------- the checker on known inputs


def test_checker_finds_a_broken_link_and_ignores_code_and_urls(tmp_path: Path) -> None:
    (tmp_path / "img").mkdir()
    (tmp_path / "img" / "ok.png").write_bytes(b"")
    page = tmp_path / "page.md"
    text = (
        "See [ok](img/ok.png#frag) and ![pic](img/ok.png) and [web](https://example.org/x) [a](#anchor).\n"
        "A `[code](not/checked.md)` span, and [gone](missing.md).\n"
        '<img src="img/nope.png" width="10">\n'
        "```python\n"
        "x = [y](z)  # [inside](fence.md)\n"
        "```\n"
        "[ref]: other/missing.md\n"
    )
    problems = broken_links(page, text)
    assert len(problems) == 3, problems
    assert "page.md:2" in problems[0] and "missing.md" in problems[0]
    assert "page.md:3" in problems[1] and "img/nope.png" in problems[1]
    assert "page.md:7" in problems[2] and "other/missing.md" in problems[2]


def test_checker_finds_bad_make_targets_and_weave_subcommands(tmp_path: Path) -> None:
    page = tmp_path / "page.md"
    text = (
        "```bash\n"
        "make run && make nosuchtarget   # make alsonot (a comment)\n"
        "cd x; .venv/bin/weave bogus --json | head\n"
        "weave show load \\\n"
        "    --json\n"
        "FOO=1 weave status\n"
        "python -m weave nothing  # not checked\n"
        "```\n"
        "```text\n"
        "make notchecked\n"
        "```\n"
    )
    problems = bad_commands(page, text, weave=frozenset({"run", "show", "status"}))
    assert len(problems) == 2, problems
    assert "page.md:2" in problems[0] and "make nosuchtarget" in problems[0]
    assert "page.md:3" in problems[1] and "weave bogus" in problems[1]


def test_help_parser_reads_rich_panels() -> None:
    text = (
        "╭─ Options ──────╮\n"
        "│ --help  <bool>  Show this message and exit. │\n"
        "╰────────────────╯\n"
        "╭─ Commands ─────╮\n"
        "│ run     Run the DAG.                │\n"
        "│ status  For every stage and unit:   │\n"
        "│         missing, corrupt or invalid. │\n"
        "│ render  Render a reference.         │\n"
        "╰────────────────╯\n"
    )
    assert parse_help(text) == {"run", "status", "render"}
