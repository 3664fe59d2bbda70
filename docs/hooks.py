"""mkdocs hooks: the site's name carries the package's version (written once, in halo_vrp),
and ``--8<-- "path"`` lines include a file of the repository.

The include is written here rather than left to ``pymdownx.snippets``, which cannot shift
headings: a results file is a page of its own (a ``#`` title, ``##`` sections), and included
as it is, its title became a second top-level heading of the page, where the contents list
stopped, and its sections sat above the page's own. Here, under a heading, the title is
dropped and the sections are nested under that heading; a file included before any heading
(the changelog page) comes as it is.
"""

import re
from pathlib import Path

from mkdocs.exceptions import PluginError

from halo_vrp import __version__

ROOT = Path(__file__).resolve().parents[1]
INCLUDE = re.compile(r'^--8<-- "([^"]+)"\s*$')
HEADING = re.compile(r"^(#{1,6}) ")


def on_config(config):
    config["site_name"] = f"halo-vrp {__version__}"
    return config


def on_page_markdown(markdown, page, config, files):
    out, level, fenced = [], 0, False
    for line in markdown.splitlines():
        if line.startswith("```"):
            fenced = not fenced
        heading = HEADING.match(line)
        if heading and not fenced:
            level = len(heading.group(1))
        include = INCLUDE.match(line)
        if include and not fenced:
            out.extend(_included(include.group(1), level))
        else:
            out.append(line)
    return "\n".join(out) + "\n"


def _included(name: str, level: int) -> list[str]:
    """The lines of ``name``; under a heading of ``level`` (0: none), without its title and
    with its ``##`` sections at ``level + 1``."""
    path = ROOT / name
    if not path.is_file():
        raise PluginError(f"included file {name} does not exist")
    lines = path.read_text().splitlines()
    if level == 0:
        return lines
    if lines and lines[0].startswith("# "):
        lines = lines[1:]
    shifted, fenced = [], False
    for line in lines:
        if line.startswith("```"):
            fenced = not fenced
        heading = HEADING.match(line)
        if heading and not fenced:
            depth = min(6, level + len(heading.group(1)) - 1)
            line = "#" * depth + line[len(heading.group(1)) :]
        shifted.append(line)
    return shifted
