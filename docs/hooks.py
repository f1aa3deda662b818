"""MkDocs hooks of the documentation site (mkdocs.yml ``hooks:``; not a page of the site).

The pages show the figures of ``results/`` where they live: a page links a figure by its path
in the repository (``../results/x.png`` from ``docs/``, so the link works on GitHub too), and
these hooks put every image of ``results/`` into the site at ``results/`` and point the links
there, so the strict build checks that each linked figure exists. The markers of the
generated blocks are taken out before Markdown reads a page (after the snippets are
included), so a block inside a paragraph or a list item renders inside it.
"""

from __future__ import annotations

import posixpath
import re
from pathlib import Path
from typing import Any

from markdown import Markdown
from markdown.extensions import Extension
from markdown.preprocessors import Preprocessor
from mkdocs.structure.files import File, Files

from experiments.reporting.pages import without_markers

ROOT = Path(__file__).resolve().parents[1]
#: The figures a page may show: every image under results/, at the same path in the site.
IMAGES = ("*.png", "*.svg", "*.gif")
LINK = re.compile(r"(!?\[[^\]]*\]\()([^)\s]+)(\))")


def on_files(files: Files, config: Any) -> Files:
    """Add every image of ``results/`` to the site, at ``results/<path>``."""
    for pattern in IMAGES:
        for image in sorted((ROOT / "results").rglob(pattern)):
            src = image.relative_to(ROOT).as_posix()
            files.append(File(src, str(ROOT), config["site_dir"], config["use_directory_urls"]))
    return files


def on_page_markdown(markdown: str, page: Any, config: Any, files: Files) -> str:
    """Links into the repository's ``results/`` written from the page's place in ``docs/``,
    rewritten to the copy of the figure in the site."""
    page_dir = posixpath.dirname(page.file.src_uri)

    def relink(match: re.Match[str]) -> str:
        target = match.group(2)
        if "://" in target or target.startswith("#"):
            return match.group(0)
        in_repo = posixpath.normpath(posixpath.join("docs", page_dir, target))
        if not in_repo.startswith("results/"):
            return match.group(0)
        return match.group(1) + posixpath.relpath(in_repo, page_dir or ".") + match.group(3)

    return LINK.sub(relink, markdown)


class _BlockMarkers(Preprocessor):
    """The generated blocks' markers out of the text (:func:`experiments.reporting.pages.without_markers`)."""

    def run(self, lines: list[str]) -> list[str]:
        return without_markers("\n".join(lines)).split("\n")


class BlockMarkers(Extension):
    """Registers :class:`_BlockMarkers` after pymdownx.snippets (32) and before raw HTML (20)."""

    def extendMarkdown(self, md: Markdown) -> None:  # noqa: N802 (Markdown's name)
        md.preprocessors.register(_BlockMarkers(md), "block_markers", 25)


def on_config(config: Any) -> Any:
    """Add :class:`BlockMarkers` to the site's Markdown extensions."""
    config["markdown_extensions"].append(BlockMarkers())
    return config
