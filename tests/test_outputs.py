"""Atomic text outputs and Markdown rendering (rdabs.outputs)."""

import numpy as np
import pandas as pd

from rdabs.outputs import to_markdown


def test_to_markdown_exact():
    df = pd.DataFrame(
        {"domain": ["four_rooms", "a|b"], "n": [1664, 12], "rate": [0.95192, np.nan], "ok": [True, False]}
    )
    md = to_markdown(df)
    expect = (
        "| domain     | n    | rate  | ok    |\n"
        "| ---------- | ---: | ----: | ----- |\n"
        "| four_rooms | 1664 | 0.952 | true  |\n"
        "| a\\|b       |   12 |   n/a | false |\n"
    )
    assert md == expect
    md = to_markdown(df, formats={"rate": "{:.1%}"}, na="-")
    assert "95.2%" in md and "|     - |" in md


def test_atomic_writes_replace_whole_files_and_leave_no_temporary(tmp_path):
    from rdabs.outputs import atomic_open, write_csv, write_text

    target = tmp_path / "sub" / "table.md"
    write_text(target, "first\n")
    assert target.read_text() == "first\n"
    try:
        with atomic_open(target) as fh:
            fh.write(b"partial")
            raise RuntimeError("killed mid-write")
    except RuntimeError:
        pass
    assert target.read_text() == "first\n"  # untouched by the failed write
    assert [p.name for p in target.parent.iterdir()] == ["table.md"]  # the temporary is gone
    df = pd.DataFrame({"a": [1, 2], "x": [0.1 + 0.2, np.nan], "s": ["u", "v"]})
    write_csv(df, tmp_path / "t.csv")
    assert (tmp_path / "t.csv").read_text() == "a,x,s\n1,0.3,u\n2,,v\n"  # 10 significant digits, no index


def test_bad_arguments_are_named(tmp_path):
    import pytest

    from rdabs.outputs import markdown_table, write_csv, write_text

    with pytest.raises(ValueError, match="text must be a str"):
        write_text(tmp_path / "a.md", b"bytes")
    with pytest.raises(ValueError, match="df must be a pandas DataFrame"):
        write_csv({"a": [1]}, tmp_path / "a.csv")
    with pytest.raises(ValueError, match="row 0 has 1 cells"):
        markdown_table(["a", "b"], [["x"]], ["l", "l"])
