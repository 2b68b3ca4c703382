"""The repository explains itself: its references resolve inside a clone.

* every ``docs/<name>.md#<anchor>`` written anywhere in the tracked files, and every Markdown link,
  names a file and an anchor that exist (docs/method.md anchors are explicit ``<a id="...">`` tags);
* every function and test named in docs/paper-map.md exists (the dotted path imports, the test
  function is defined in its file);
* no tracked file cites something a clone cannot resolve: notes kept outside the repository, "spec
  <number>" citations, issue numbers, local paths;
* every paper citation names an item the paper has (Sections 1-7 and their subsections, Appendices
  A-G, Definitions 1-6, Lemmas 1-5, Theorem 1, Propositions 1-2, Algorithms 1-2, equations (1)-(44),
  Figures 1-2, Tables 1-2).

Each check is a function of the file texts, so the tests also plant a bad reference and check that it
is reported.
"""

from __future__ import annotations

import ast
import importlib
import os
import re
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
THIS = Path(__file__).resolve().relative_to(ROOT).as_posix()
BINARY_SUFFIXES = {".h5", ".png", ".pdf", ".gz", ".zip", ".npz", ".npy", ".pkl", ".jpg", ".jpeg", ".svg"}
UNTRACKED_DIRS = {".git", "results", "logs", "benchmarks", ".snakemake", "__pycache__", ".pytest_cache"}


def tracked_texts(root: Path = ROOT) -> dict[str, str]:
    """``{relative path: text}`` of the tracked text files (git ls-files; a plain walk without git)."""
    try:
        out = subprocess.run(["git", "ls-files", "-z"], cwd=root, capture_output=True, check=True).stdout
        rels = [r.decode() for r in out.split(b"\0") if r]
    except (OSError, subprocess.CalledProcessError):
        rels = []
        for dirpath, dirnames, filenames in os.walk(root):
            dirnames[:] = [d for d in dirnames if d not in UNTRACKED_DIRS and not d.endswith(".egg-info")]
            rels += [Path(dirpath, f).relative_to(root).as_posix() for f in filenames]
    texts = {}
    for rel in rels:
        p = root / rel
        if p.suffix.lower() in BINARY_SUFFIXES or not p.is_file():
            continue
        data = p.read_bytes()
        if b"\0" in data[:8192]:
            continue
        try:
            texts[rel] = data.decode("utf-8")
        except UnicodeDecodeError:
            continue
    return texts


@pytest.fixture(scope="module")
def texts():
    t = tracked_texts()
    assert "docs/method.md" in t and "README.md" in t, "docs/method.md and README.md must be tracked"
    return t


def _line(text: str, pos: int) -> int:
    return text.count("\n", 0, pos) + 1


# ------------------------------------------------------------------------------------------------
# (a) anchors and links
# ------------------------------------------------------------------------------------------------

ANCHOR_TAG = re.compile(r'<a id="([^"]+)"></a>')
HEADING = re.compile(r"^(#{1,6})\s+(.*?)\s*$", re.M)
PLAIN_REF = re.compile(r"(?<![\w/.-])docs/([\w.-]+\.md)#([A-Za-z0-9_][\w-]*)")
MD_LINK = re.compile(r"\]\(([^()\s]+)\)")
GOOD_ANCHOR = re.compile(r"[a-z][a-z0-9]*(?:-[a-z0-9]+)*")


def _slug(heading: str) -> str:
    """GitHub's heading id: lower case, punctuation dropped, spaces to hyphens."""
    h = re.sub(r"[`*_]", "", heading.strip().lower())
    h = re.sub(r"[^\w\- ]", "", h)
    return h.replace(" ", "-")


def anchors_of(md: str) -> set[str]:
    """Explicit ``<a id>`` anchors and GitHub heading slugs of a Markdown text (code blocks skipped)."""
    prose = re.sub(r"```.*?```", "", md, flags=re.S)
    return set(ANCHOR_TAG.findall(prose)) | {_slug(m.group(2)) for m in HEADING.finditer(prose)}


def bad_doc_references(texts: dict[str, str]) -> list[str]:
    """Plain-text ``docs/<name>.md#<anchor>`` references whose file or anchor does not exist."""
    anchors = {rel: anchors_of(t) for rel, t in texts.items() if rel.startswith("docs/") and rel.endswith(".md")}
    bad = []
    for rel, text in texts.items():
        if rel == THIS:
            continue
        for m in PLAIN_REF.finditer(text):
            doc, anchor = "docs/" + m.group(1), m.group(2)
            if doc not in anchors:
                bad.append(f"{rel}:{_line(text, m.start())}: {m.group(0)} (no file {doc})")
            elif anchor not in anchors[doc]:
                bad.append(f"{rel}:{_line(text, m.start())}: {m.group(0)} (no anchor #{anchor} in {doc})")
    return bad


def bad_markdown_links(texts: dict[str, str]) -> list[str]:
    """Relative links of tracked Markdown files whose target file or ``#anchor`` does not exist."""
    bad = []
    for rel, text in texts.items():
        if not rel.endswith(".md"):
            continue
        prose = re.sub(r"```.*?```", "", text, flags=re.S)
        for m in MD_LINK.finditer(prose):
            target = m.group(1)
            if re.match(r"[a-z]+:", target):  # http:, https:, mailto:
                continue
            path, _, anchor = target.partition("#")
            dest = os.path.normpath(os.path.join(os.path.dirname(rel), path)) if path else rel
            dest = dest.replace(os.sep, "/")
            if dest not in texts and not (ROOT / dest).exists():
                bad.append(f"{rel}: link ({target}): no file {dest}")
                continue
            if anchor and dest.endswith(".md"):
                if anchor not in anchors_of(texts.get(dest) or (ROOT / dest).read_text()):
                    bad.append(f"{rel}: link ({target}): no anchor #{anchor} in {dest}")
    return bad


def anchor_layout_problems(md: str) -> list[str]:
    """docs/method.md anchors: unique, lower-case-hyphenated, each section heading preceded by one
    (an anchor line right before the heading; row anchors sit in the first cell of a table row)."""
    lines = md.split("\n")
    problems, seen = [], {}
    in_code = False
    for i, line in enumerate(lines):
        if line.startswith("```"):
            in_code = not in_code
            continue
        if in_code:
            continue
        for a in ANCHOR_TAG.findall(line):
            if a in seen:
                problems.append(f"line {i + 1}: anchor {a!r} also on line {seen[a]}")
            seen[a] = i + 1
            if not GOOD_ANCHOR.fullmatch(a) or re.search(r"\d+(?:\.\d+)+", a):
                problems.append(f"line {i + 1}: anchor {a!r} is not a short lower-case hyphenated name")
        stripped = line.strip()
        if ANCHOR_TAG.fullmatch(stripped):
            j = i + 1
            while j < len(lines) and ANCHOR_TAG.fullmatch(lines[j].strip()):
                j += 1
            if j >= len(lines) or not lines[j].startswith("#"):
                problems.append(f"line {i + 1}: anchor line not right before a heading")
        elif ANCHOR_TAG.search(line) and not stripped.startswith("|"):
            problems.append(f"line {i + 1}: anchor inside prose (put it before a heading or in a table row)")
        if re.match(r"#{2,3} ", line) and not (i > 0 and ANCHOR_TAG.fullmatch(lines[i - 1].strip())):
            problems.append(f"line {i + 1}: heading {stripped!r} has no anchor line before it")
    return problems


def test_doc_anchor_references_resolve(texts):
    bad = bad_doc_references(texts)
    assert not bad, "references to missing docs anchors:\n" + "\n".join(bad)


def test_markdown_links_resolve(texts):
    bad = bad_markdown_links(texts)
    assert not bad, "broken Markdown links:\n" + "\n".join(bad)


def test_method_anchors_are_stable_names_before_headings(texts):
    problems = anchor_layout_problems(texts["docs/method.md"])
    assert not problems, "docs/method.md anchors:\n" + "\n".join(problems)


def test_reference_checks_catch_planted_bad_references(texts):
    planted = dict(texts)
    planted["src/rdabs/planted.py"] = '"""See docs/method.md#no-such-anchor and docs/nowhere.md#x."""\n'
    planted["docs/planted.md"] = "[a](method.md#missing-anchor) [b](missing-file.md) [c](#conventions)\n"
    bad = bad_doc_references(planted)
    assert any("#no-such-anchor" in b for b in bad) and any("docs/nowhere.md" in b for b in bad), bad
    assert not any("docs/method.md#ladders" in b for b in bad)
    links = bad_markdown_links(planted)
    assert any("missing-anchor" in b for b in links) and any("missing-file.md" in b for b in links), links
    assert any("(#conventions)" in b for b in links), links  # docs/planted.md has no #conventions itself
    layout = anchor_layout_problems('<a id="ok"></a>\n## Fine\n\n## No anchor\n<a id="Spec-4.7"></a>\ntext\n')
    assert any("no anchor line" in p for p in layout) and any("Spec-4.7" in p for p in layout), layout
    assert any("not right before a heading" in p for p in layout), layout


# ------------------------------------------------------------------------------------------------
# (b) docs/paper-map.md
# ------------------------------------------------------------------------------------------------

DOTTED = re.compile(r"`(rdabs(?:\.\w+)+)`")
TEST_REF = re.compile(r"`(tests/[\w/]+\.py)::(\w+(?:::\w+)?)`")


def resolve(dotted: str):
    """Import the longest module prefix of ``dotted`` and follow the remaining attributes."""
    parts = dotted.split(".")
    for k in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:k]))
        except ImportError:
            continue
        for attr in parts[k:]:
            obj = getattr(obj, attr)
        return obj
    raise ImportError(dotted)


def defined_tests(path: Path) -> set[str]:
    """``name`` and ``Class::name`` of the test functions defined in a test file."""
    tree = ast.parse(path.read_text())
    out = set()
    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and node.name.startswith("test"):
            out.add(node.name)
        elif isinstance(node, ast.ClassDef):
            for sub in node.body:
                if isinstance(sub, (ast.FunctionDef, ast.AsyncFunctionDef)) and sub.name.startswith("test"):
                    out.add(f"{node.name}::{sub.name}")
    return out


def paper_map_problems(md: str, root: Path = ROOT) -> list[str]:
    """Missing functions or tests named in a paper-map text, and table rows that name none."""
    problems = []
    for dotted in sorted(set(DOTTED.findall(md))):
        try:
            obj = resolve(dotted)
        except (ImportError, AttributeError) as e:
            problems.append(f"{dotted}: does not import ({type(e).__name__}: {e})")
            continue
        if not callable(obj):
            problems.append(f"{dotted}: not a function or class")
    cache = {}
    for path, name in sorted(set(TEST_REF.findall(md))):
        p = root / path
        if not p.is_file():
            problems.append(f"{path}::{name}: no file {path}")
            continue
        if path not in cache:
            cache[path] = defined_tests(p)
        if name not in cache[path]:
            problems.append(f"{path}::{name}: no such test function")
    for line in md.splitlines():
        cells = [c.strip() for c in re.split(r"(?<!\\)\|", line.strip().strip("|"))]
        if not line.startswith("|") or set(line) <= set("|-: ") or cells[0] == "paper item":
            continue
        if not DOTTED.search(line) or not TEST_REF.search(line):
            problems.append(f"row without a function or a test: {line[:100]}")
    return problems


def test_paper_map_names_existing_functions_and_tests(texts):
    md = texts["docs/paper-map.md"]
    assert len(set(DOTTED.findall(md))) >= 40 and len(set(TEST_REF.findall(md))) >= 60
    problems = paper_map_problems(md)
    assert not problems, "docs/paper-map.md:\n" + "\n".join(problems)


def test_code_named_in_the_docs_exists(texts):
    """Every backticked ``rdabs.<...>`` name in docs/*.md imports (modules, functions, constants)."""
    bad = []
    for rel, text in texts.items():
        if rel.startswith("docs/") and rel.endswith(".md"):
            for dotted in sorted(set(DOTTED.findall(text))):
                try:
                    resolve(dotted)
                except (ImportError, AttributeError) as e:
                    bad.append(f"{rel}: {dotted} ({type(e).__name__}: {e})")
    assert not bad, "names in the docs that do not exist:\n" + "\n".join(bad)


def test_paper_map_check_catches_planted_bad_entries():
    md = (
        "| paper item | what | implemented by | checked by |\n|---|---|---|---|\n"
        "| eq. (1) | x | `rdabs.plan.operators.backup` | `tests/plan/test_operators.py::test_no_such_test` |\n"
        "| eq. (2) | x | `rdabs.plan.operators.no_such_function` | `tests/no_such_file.py::test_x` |\n"
        "| eq. (3) | x | `rdabs.no_such_module.f` | `tests/plan/test_operators.py::test_greedy_ties_to_lowest_action` |\n"
        "| eq. (4) | a row that names nothing | - | - |\n"
    )
    problems = "\n".join(paper_map_problems(md))
    for expected in (
        "test_no_such_test",
        "no_such_function",
        "no_such_file.py",
        "rdabs.no_such_module.f",
        "names nothing",
    ):
        assert expected in problems, (expected, problems)
    assert "rdabs.plan.operators.backup" not in problems
    assert "test_greedy_ties_to_lowest_action" not in problems


# ------------------------------------------------------------------------------------------------
# (c) nothing a clone cannot resolve
# ------------------------------------------------------------------------------------------------

UNRESOLVABLE = {
    "notes kept outside the repository": re.compile(r"shared/"),
    "the method notes": re.compile(r"reproduction[- _]spec", re.I),
    "the SLURM note": re.compile(r"slurm-single-nod[e]"),  # [e]: this line must not match itself
    "a 'spec <number>' citation": re.compile(r"\bspec(?:'s)?[ \t,]*(?:section|sec\.|§|row|option)?[ \t]*\d", re.I),
    "a 'spec-<number>' citation": re.compile(r"\bspec-\d", re.I),
    "'the spec'": re.compile(r"\bthe spec\b", re.I),
    "'spec's'": re.compile(r"\bspec's\b", re.I),
    "an issue number": re.compile(r"\bissues?[ \t]*#?[ \t]*\d", re.I),
    "a local path": re.compile(r"/work/|/tmp/notes"),
    "how the work was organised": re.compile(
        r"\b(?:helper|other) sessions?\b|\bhelpers-brief\b|\bfor the lead\b", re.I
    ),
}


def unresolvable_references(texts: dict[str, str]) -> list[str]:
    bad = []
    for rel, text in texts.items():
        if rel == THIS:
            continue
        for what, rx in UNRESOLVABLE.items():
            for m in rx.finditer(text):
                line = text.split("\n")[_line(text, m.start()) - 1].strip()
                bad.append(f"{rel}:{_line(text, m.start())}: {what}: {line[:140]}")
    return bad


def test_no_reference_a_clone_cannot_resolve(texts):
    bad = unresolvable_references(texts)
    assert not bad, "references a clone cannot resolve:\n" + "\n".join(bad)


@pytest.mark.parametrize(
    "planted",
    [
        "see ../" + "shared/notes/x.md",  # split so that this file names no such path
        "(reproduction spec, section 9)",
        "traps: slurm-single-" + "node.md",
        "(spec 4.7)",
        "Spec 6.3a: cold",
        "spec 9 row 12",
        "spec-9 options",
        "the spec's rule",
        "as in the spec)",
        "Benchmark (issue " + "3)",
        "read /work/main/results",
        "while other " + "sessions loaded the machine",
    ],
)
def test_unresolvable_check_catches_planted_reference(planted):
    assert unresolvable_references({"src/rdabs/planted.py": f'"""{planted}"""\n'}), planted


def test_unresolvable_check_leaves_code_identifiers_alone():
    ok = 'FACTOR_SPECS = ()\nspec = block["rd"]\ndef expand_ladder(spec): ...\nx = spec["max"]\n# docs/method.md#ladders\n'
    assert unresolvable_references({"src/rdabs/ok.py": ok}) == []


# ------------------------------------------------------------------------------------------------
# paper citations name items the paper has
# ------------------------------------------------------------------------------------------------

PAPER_SECTIONS = {"1", "2", "3", "4", "4.1", "4.2", "5", "5.1", "5.2", "6", "6.1", "6.2", "7"}
PAPER_APPENDIX_PARTS = {"A": 3, "B": 5, "C": 0, "D": 0, "E": 0, "F": 2, "G": 3}
PAPER_COUNTS = {
    "Definition": 6,
    "Lemma": 5,
    "Theorem": 1,
    "Proposition": 2,
    "Algorithm": 2,
    "equation": 44,
    "Figure": 2,
    "Table": 2,
}
CITATIONS = [
    ("Section", re.compile(r"\b(?:Secs?\.|Sections?)[ \t]+(\d+(?:\.\d+)?)")),
    ("Appendix", re.compile(r"\b(?:App\.|Appendix|Appendices)[ \t]+([A-Z](?:\.\d+)?)\b")),
    ("Definition", re.compile(r"\b(?:Def\.|Definitions?)[ \t]+(\d+)")),
    ("Lemma", re.compile(r"\bLemmas?[ \t]+(\d+)")),
    ("Theorem", re.compile(r"\bTheorems?[ \t]+(\d+)")),
    ("Proposition", re.compile(r"\b(?:Prop\.|Propositions?)[ \t]+(\d+)")),
    ("Algorithm", re.compile(r"\b(?:Alg\.|Algorithms?)[ \t]+(\d+)")),
    ("equation", re.compile(r"\beqs?\.[ \t]*\((\d+)\)")),
    ("Figure", re.compile(r"\b(?:Fig\.|Figures?)[ \t]+(\d+)")),
    ("Table", re.compile(r"\bTables?[ \t]+(\d+)")),
]


def paper_citation_problems(texts: dict[str, str]) -> list[str]:
    bad = []
    for rel, text in texts.items():
        if rel == THIS:
            continue
        for kind, rx in CITATIONS:
            for m in rx.finditer(text):
                v = m.group(1)
                if kind == "Section":
                    ok = v in PAPER_SECTIONS
                elif kind == "Appendix":
                    letter, _, part = v.partition(".")
                    ok = letter in PAPER_APPENDIX_PARTS and (not part or 1 <= int(part) <= PAPER_APPENDIX_PARTS[letter])
                else:
                    ok = 1 <= int(v) <= PAPER_COUNTS[kind]
                if not ok:
                    bad.append(f"{rel}:{_line(text, m.start())}: {m.group(0)!r}: the paper has no such {kind.lower()}")
    return bad


def test_paper_citations_name_items_the_paper_has(texts):
    bad = paper_citation_problems(texts)
    assert not bad, "paper citations that do not exist in the paper:\n" + "\n".join(bad)


@pytest.mark.parametrize(
    "planted", ["paper App. H", "App. G.4", "eq. (45)", "Algorithm 3", "Definition 7", "Lemma 6", "Sec. 5.3", "Fig. 3"]
)
def test_paper_citation_check_catches_planted_item(planted):
    assert paper_citation_problems({"src/rdabs/planted.py": f"# {planted}\n"}), planted


def test_paper_citation_check_accepts_existing_items():
    ok = "# paper Sec. 6.1, App. G.3, eq. (44), Algorithm 2, Def. 6, Lemma 5, Theorem 1, Prop. 2, Fig. 2, Table 2\n"
    assert paper_citation_problems({"src/rdabs/ok.py": ok}) == []


# ------------------------------------------------------------------------------------------------
# the table of choices agrees with config.yaml
# ------------------------------------------------------------------------------------------------


def choice_table_mismatches(md: str, resolved: dict) -> list[str]:
    """Rows of the choices table whose config key is one plain key and whose `paper` / `exact` cells
    start with a plain value: that value must be the key's value in the resolved variant."""
    out = []
    for line in md.splitlines():
        if not line.startswith('| <a id="choice-'):
            continue
        cells = [c.strip() for c in re.split(r"(?<!\\)\|", line.strip().strip("|"))]
        key, vals = cells[4], cells[5:7]
        m = re.fullmatch(r"`([\w.]+)`(?: \(.*\))?", key)
        if not m:
            continue
        for variant, cell in zip(("paper", "exact"), vals):
            v = re.match(r"`([^`]+)`", cell)
            if not v:
                continue
            node = resolved[variant]
            try:
                for part in m.group(1).split("."):
                    node = node[part]
            except (KeyError, TypeError):
                out.append(f"{cells[0][-3:]}: config key {m.group(1)} does not exist")
                break
            if str(node).lower() != v.group(1).lower():
                out.append(f"{m.group(1)}: table says {variant} = {v.group(1)}, config.yaml gives {node!r}")
    return out


def _merged(base: dict, override: dict) -> dict:
    """``config.yaml`` variant semantics: mappings merge key by key, other values replace."""
    out = dict(base)
    for k, v in (override or {}).items():
        out[k] = _merged(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def test_choices_table_matches_config(texts):
    import yaml

    cfg = yaml.safe_load(texts["config.yaml"])
    resolved = {v: _merged(cfg["defaults"], cfg["variant_overrides"][v]) for v in ("paper", "exact")}
    md = texts["docs/method.md"]
    assert md.count('| <a id="choice-') == 16
    bad = choice_table_mismatches(md, resolved)
    assert not bad, "docs/method.md#choices disagrees with config.yaml:\n" + "\n".join(bad)
    planted = md.replace("| `rd.warm_start` | `false` |", "| `rd.warm_start` | `true` |")
    assert any("rd.warm_start" in b for b in choice_table_mismatches(planted, resolved))
