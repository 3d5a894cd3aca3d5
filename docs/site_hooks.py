"""mkdocs hooks of the documentation site (docs/mkdocs.yml):

- the Rust crate's reference, built by `cargo doc` into target/doc, is
  served under rust/, so that the site's links to it are checked like any
  other link;
- the pages' figures (docs/*.png), which the same-dir plugin leaves out with
  every other file of the folder's top level that is not a page, are put back.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from mkdocs.structure.files import File, Files

RUST_DOC = Path(__file__).resolve().parent.parent / "target" / "doc"


DOCS = Path(__file__).resolve().parent


def on_files(files: Files, config: Any) -> Files:
    for figure in sorted(DOCS.glob("*.png")):
        if figure.name not in files.src_uris:
            files.append(File.generated(config, figure.name, abs_src_path=str(figure)))
    if not (RUST_DOC / "fvvha_plant" / "index.html").is_file():
        # Without it, the links to rust/ are reported as broken.
        return files
    # Its .md files are licence texts of its fonts, not pages.
    for path in sorted(p for p in RUST_DOC.rglob("*") if p.is_file() and p.suffix != ".md"):
        files.append(File.generated(config, "rust/" + path.relative_to(RUST_DOC).as_posix(), abs_src_path=str(path)))
    return files
