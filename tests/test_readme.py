"""The README's generated parts cannot go stale."""
from __future__ import annotations

import pathlib

from geoillum.config.options import OPTIONS, PRESETS, markdown_table

ROOT = pathlib.Path(__file__).resolve().parents[1]


def test_readme_opens_with_the_two_commands():
    text = (ROOT / "README.md").read_text()
    head = text[: text.index("## Use")]
    assert "make run" in head and "make test" in head


def test_readme_options_table_is_the_registry():
    text = (ROOT / "README.md").read_text()
    assert markdown_table() in text, "README options table is stale: paste geoillum.config.options.markdown_table()"


def test_undeger2009_preset_turns_every_beyond_paper_option_off():
    assert PRESETS["undeger2009"] == {}
    for key, opt in OPTIONS.items():
        if not opt.paper:
            assert opt.default in (False, "none"), f"{key} is beyond the paper but on by default"


def test_readme_scale_out_section_is_docs_scale_out():
    """docs/scale-out.md is the README's "Scale-out" section (less its leading comment)."""
    import re

    text = (ROOT / "README.md").read_text()
    start = text.index("## Scale-out\n")
    end = text.index("\n## ", start + 1)
    doc = re.sub(r"\A<!--.*?-->\s*", "", (ROOT / "docs" / "scale-out.md").read_text(), flags=re.S)
    assert text[start + len("## Scale-out\n"):end].strip() == doc.strip(), \
        "README 'Scale-out' differs from docs/scale-out.md: paste the doc into the README section"
