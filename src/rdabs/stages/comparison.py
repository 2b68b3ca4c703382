"""The ``comparison`` runner: results/comparison.{md,csv} from both variants' tables."""

from __future__ import annotations

import pandas as pd

from rdabs.comparison import compare, comparison_markdown
from rdabs.stages.tables import write_csv, write_text


def run(inputs, outputs, params, *, variant, domain, log, results_root):
    variants = tuple(params["variants"])
    tables = {v: {} for v in variants}
    for key, path in inputs.items():
        name, v = key.rsplit("_", 1)
        tables[v][{"table1": "table1", "scaling": "scaling", "table2": "table2", "certificates": "certificates"}[name]] = pd.read_csv(path)
    df = compare(tables, params["resolved"], variants)
    write_csv(df, outputs["csv"])
    write_text(outputs["md"], comparison_markdown(df, variants))
    log(f"{len(df)} compared numbers")
