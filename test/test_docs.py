"""The docs against the code: pages reachable, commands and flags that parse, interfaces
listed, results with their provenance, no history in the pages."""

from __future__ import annotations

import re

import pytest

from hct_rov_control.cli import COMMANDS, build_parser

from conftest import REPO

DOCS = REPO / 'docs'
PAGES = sorted(DOCS.rglob('*.md'))
TEXTS = {p: p.read_text() for p in [REPO / 'README.md', *PAGES]}


def test_the_readme_is_a_landing_page_that_reaches_every_page():
    readme = (REPO / 'README.md').read_text()
    assert len(readme.splitlines()) <= 250
    linked = set(re.findall(r'\]\((docs/[^)#]+)\)', readme))
    for page in PAGES:
        rel = page.relative_to(REPO).as_posix()
        if page.parent == DOCS:
            assert rel in linked, f'{rel} is not linked from the README'
    assert 'docs/results/' in linked
    for page in PAGES:  # every relative link of every page leads somewhere
        for target in re.findall(r'\]\(([^)#:]+)\)', TEXTS[page]):
            assert (page.parent / target).exists(), (page, target)


def _subparsers():
    parser = build_parser()
    action = next(a for a in parser._actions if a.dest == 'command')
    return action.choices


def test_every_command_and_flag_the_docs_name_parses():
    sub = _subparsers()
    named = 0
    for path, text in TEXTS.items():
        for command, rest in re.findall(r'hct-rov ([a-z][a-z-]*)([^`\n]*)', text):
            if command in ('test',):
                continue
            assert command in COMMANDS, f'{path.name}: `hct-rov {command}` is no command'
            options = {o for a in sub[command]._actions for o in a.option_strings}
            for flag in re.findall(r'(?<![\w-])(--[a-z][a-z-]*)', rest):
                assert flag in options, f'{path.name}: `hct-rov {command} {flag}` does not parse'
                named += 1
    assert named > 50


def test_every_interface_is_listed():
    nodes = (DOCS / 'nodes.md').read_text()
    for kind in ('msg', 'action'):
        for path in sorted((REPO / 'msg_defs' / kind).glob(f'*.{kind}')):
            assert f'`{kind}/{path.stem}`' in nodes, f'{kind}/{path.stem} is not in docs/nodes.md'


@pytest.mark.parametrize('path', sorted((DOCS / 'results').glob('*.md')), ids=lambda p: p.name)
def test_every_results_file_carries_its_provenance(path):
    text = path.read_text()
    for field in ('- command: `hct-rov ', '- commit: ', '- date: ', '- CPU: ', '- Python: ',
                  '- load average (1, 5, 15 min) before: '):
        assert field in text, (path.name, field)


def test_no_page_keeps_history():
    """History is git's and the changelog's: no page names a session, an issue number or a
    commit (the results' provenance lines aside)."""
    for path, text in TEXTS.items():
        for k, line in enumerate(text.splitlines()):
            if line.startswith('- commit: ') and 'results' in path.parts:
                continue
            assert not re.search(r'(?i)\bsessions? [0-9]|\bissues? [0-9]', line), (path.name, k, line)
            assert not re.search(r'\b[0-9a-f]{7,40}\b', line) or not re.search(
                r'\b(?=[0-9a-f]*[a-f])(?=[0-9a-f]*[0-9])[0-9a-f]{7,40}\b', line), \
                (path.name, k, line)
