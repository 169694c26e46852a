"""Write docs/cli.md from the click definitions of the ``uavtl`` command.

    python docs/make_cli_docs.py > docs/cli.md

Every command with its help text and examples, its usage line and every option as ``--help``
shows it. tests/test_docs.py checks that the committed file is what this prints, so a changed
option fails the tests until the page is made again.
"""

from __future__ import annotations

import inspect
import os
import re
import sys

# The help texts must not depend on the environment of whoever runs this.
for name in ("UAVTL_WORKDIR", "COLUMNS"):
    os.environ.pop(name, None)

import click  # noqa: E402

from uavtl_cli.cli.main import cli  # noqa: E402

HEADER = """# Command-line reference

Every `uavtl` command and option, as `uavtl COMMAND --help` shows them. This page is generated
from the command definitions by `python docs/make_cli_docs.py > docs/cli.md`; do not edit it by
hand. What the commands compute: [model.md](model.md); training keys for `--config`:
[training.md](training.md).
"""


def cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def help_blocks(text: str) -> list[str]:
    """A click help text as Markdown: prose paragraphs joined, and the paragraphs click keeps
    as they are (marked with \\b: the examples) as a heading line and a code block."""
    out: list[str] = []
    for para in re.split(r"\n\s*\n", inspect.cleandoc(text)):
        lines = para.split("\n")
        if lines[0].strip() == "\b":
            lines = [line for line in lines[1:] if line.strip()]
            code = [line for line in lines if line.startswith((" ", "\t"))]
            prose = [line for line in lines if not line.startswith((" ", "\t"))]
            out += [" ".join(prose)] if prose else []
            out.append("```bash\n" + "\n".join(line.strip() for line in code) + "\n```")
        else:
            out.append(" ".join(line.strip() for line in lines if line.strip()))
    return [block for block in out if block]


def option_rows(command: click.Command, ctx: click.Context) -> list[str]:
    rows = ["| option | description |", "|---|---|"]
    for param in command.get_params(ctx):
        if getattr(param, "hidden", False):
            continue
        record = param.get_help_record(ctx)
        if record is None:  # an argument
            rows.append(f"| `{param.human_readable_name}` (argument) | |")
            continue
        opts, text = record
        rows.append(f"| `{cell(opts)}` | {cell(text)} |")
    return rows


def command_page(name: str, command: click.Command, parent: click.Context) -> list[str]:
    ctx = click.Context(command, info_name=name, parent=parent)
    lines = [f"## `uavtl {name}`", ""]
    for block in help_blocks(command.help or ""):
        lines += [block, ""]
    usage = command.get_usage(ctx).replace("Usage: ", "")
    lines += ["```", usage, "```", ""]
    lines += option_rows(command, ctx)
    lines.append("")
    return lines


def main() -> None:
    root = click.Context(cli, info_name="uavtl", **cli.context_settings)
    lines = [HEADER]
    lines += ["## `uavtl`", ""]
    for block in help_blocks(cli.help or ""):
        lines += [block, ""]
    lines += option_rows(cli, root)
    lines.append("")
    commands = [(n, c) for n, c in cli.commands.items() if not getattr(c, "hidden", False)]
    lines += ["Commands: " + ", ".join(f"[`{n}`](#uavtl-{n})" for n, _ in commands) + ".", ""]
    for name, command in commands:
        lines += command_page(name, command, root)
    sys.stdout.write("\n".join(lines).rstrip() + "\n")


if __name__ == "__main__":
    main()
