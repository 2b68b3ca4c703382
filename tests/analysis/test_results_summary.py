"""The results page shows the input tables' values, per compared variant, and skips missing tables."""

import pandas as pd

from rdabs.analysis.results_summary import certificate_rows, results_markdown


def _tables(shift: float):
    return {
        "table1": pd.DataFrame({"domain": ["taxi"], "n_pairs": [3006], "adaptive_rate": [0.159 + shift], "extra": [9]}),
        "scaling": pd.DataFrame({"N": [2, 3], "total_rate": [0.229 + shift, 0.092], "max_d": [6.885, 7.988]}),
        "certificates": pd.DataFrame(
            {
                "domain": ["taxi", "taxi"],
                "kind": ["all_abstract", "fixed"],
                "checkpoints": [1321, 7],
                "violations": [0, 5],
                "informative_share": [0.25, 1.0],
            }
        ),
    }


def test_every_value_of_the_inputs_is_on_the_page_under_its_variant():
    md = results_markdown({"paper": _tables(0.0), "exact": _tables(0.5)}, ["paper", "exact"])
    paper, exact = md.split("## `exact` variant")
    assert "## `paper` variant" in paper
    assert "0.159" in paper and "0.659" in exact
    assert "0.229" in paper and "0.729" in exact
    assert "3006" in paper and "7.988" in exact
    assert "extra" not in md  # only the listed columns
    assert "1321" in paper and "| 7 " not in paper  # only the per-domain aggregate certificate rows
    assert "Table 2" not in paper.split("# Results", 1)[1].split("## `paper`")[1]  # no Table 2 input, no Table 2


def test_only_the_two_compared_variants_and_a_subset_without_sysadmin():
    t = _tables(0.0)
    del t["scaling"]
    md = results_markdown({"paper": t, "exact": t, "ablate_warm": t}, ["paper", "exact", "ablate_warm"])
    assert "ablate_warm" not in md
    assert "SysAdmin scaling (" not in md


def test_certificate_rows_keeps_the_aggregate_rows():
    df = _tables(0.0)["certificates"]
    assert certificate_rows(df)["checkpoints"].tolist() == [1321]
    assert certificate_rows(df.drop(columns="kind")).shape[0] == 2
