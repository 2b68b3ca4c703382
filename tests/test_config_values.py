"""Config values that the JSON schema's bounds let through are refused by ``validate_config``, naming
the key: NaN and infinities anywhere, dense ladders that would not terminate (a step that does not
advance the value in floating point) or would be huge (more than ``MAX_RUNGS`` rungs), negative
betas, and an empty ``sysadmin_n`` while ``domains`` lists ``sysadmin``. The same cases through
``snakemake`` are in ``tests/workflow/test_config_values_snakemake.py``; the cases are listed once in
``tests/config_value_cases.py``."""

import copy
import json
import math
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
import yaml
from config_value_cases import BAD_VALUES, HANG_CASES, INF, NAN

from rdabs.config import ConfigError, expand_ladder, non_finite_numbers, validate_config
from rdabs.rd.ladder import MAX_RUNGS, dense_ladder

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def cfg():
    return yaml.safe_load(open(ROOT / "config.yaml"))


def _in_capped_child(code: str, stdin: str = "", timeout: float = 60.0) -> subprocess.CompletedProcess:
    """Run ``code`` in a child Python with a 2 GB address-space cap and a timeout, so that a
    regression to the old behaviour (a loop that never ends while memory grows) fails the test
    (``TimeoutExpired`` or a non-zero exit) instead of hanging the machine."""
    prologue = "import resource\nresource.setrlimit(resource.RLIMIT_AS, (2 << 30, 2 << 30))\n"
    return subprocess.run(
        [sys.executable, "-c", prologue + textwrap.dedent(code)],
        input=stdin,
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def _validate_in_subprocess(config: dict) -> subprocess.CompletedProcess:
    """``validate_config(config)`` in a capped child; exit status 3 and the message on ConfigError."""
    code = """
        import json, sys
        from rdabs.config import ConfigError, validate_config
        try:
            validate_config(json.loads(sys.stdin.read()))
        except ConfigError as e:
            print(e)
            sys.exit(3)
        """
    return _in_capped_child(code, json.dumps(config, allow_nan=True))


def test_default_config_has_no_non_finite_number(cfg):
    assert non_finite_numbers(cfg) == []
    assert validate_config(copy.deepcopy(cfg))


@pytest.mark.parametrize("case, mutate, message", BAD_VALUES, ids=[c[0] for c in BAD_VALUES])
def test_bad_value_is_refused_naming_the_key(cfg, case, mutate, message):
    bad = copy.deepcopy(cfg)
    mutate(bad)
    if case in HANG_CASES:
        proc = _validate_in_subprocess(bad)  # raises subprocess.TimeoutExpired on a hang
        assert proc.returncode == 3, proc.stdout + proc.stderr
        text = proc.stdout
    else:
        with pytest.raises(ConfigError) as err:
            validate_config(bad)
        text = str(err.value)
    assert re.search(message, text), text


def test_every_non_finite_number_is_listed():
    c = {"a": [1.0, NAN, {"b": INF}], "c": {"d": -INF, "e": 2, "f": True, "g": "nan"}}
    msgs = non_finite_numbers(c)
    assert [m.split(":")[0] for m in msgs] == ["config key a[1]", "config key a[2].b", "config key c.d"]


def test_empty_sysadmin_n_is_fine_without_sysadmin(cfg):
    c = copy.deepcopy(cfg)
    c.update(domains=["taxi"], sysadmin_n=[])
    assert validate_config(c)["sysadmin_n"] == []


# ------------------------------------------------------------------------------------------------
# dense_ladder itself


@pytest.mark.parametrize(
    "args, message",
    [
        ((-5, 1, 1), r"beta_min must be >= 0"),
        ((-1e-12, 1, 0.5), r"beta_min must be >= 0"),
        ((0, 1, 1e-300), r"step 1e-300 does not advance beta_max = 1"),
        ((5, 5, 1e-300), r"does not advance beta_max = 5"),
        ((1e6, 2e6, 1e-11), r"does not advance"),
        ((0, 1e6, 1e-4), rf"more than the limit of {MAX_RUNGS}"),
        ((0, 1, 0), r"step must be > 0"),
        ((0, 1, NAN), r"step must be a finite number"),
        ((0, INF, 1), r"beta_max must be a finite number"),
        ((2, 1, 0.5), r"beta_max \(1\) must be >= beta_min \(2\)"),
    ],
)
def test_dense_ladder_refuses(args, message):
    if "advance" in message or "limit" in message:  # used to hang: run capped
        code = f"""
            import sys
            from rdabs.rd.ladder import dense_ladder
            try:
                dense_ladder(*{args!r})
            except ValueError as e:
                print(e)
                sys.exit(3)
            """
        proc = _in_capped_child(code)
        assert proc.returncode == 3, proc.stdout + proc.stderr[-2000:]
        assert re.search(message, proc.stdout), proc.stdout
        return
    with pytest.raises(ValueError, match=message):
        dense_ladder(*args)


def test_dense_ladder_rung_limit_is_exact():
    lad = dense_ladder(0, MAX_RUNGS - 1, 1)
    assert len(lad) == MAX_RUNGS and lad[0] == 0 and lad[-1] == MAX_RUNGS - 1
    with pytest.raises(ValueError, match="more than the limit"):
        dense_ladder(0, MAX_RUNGS, 1)  # MAX_RUNGS + 1 rungs: small enough to generate if unchecked
    # every rung of an accepted ladder is finite, >= 0 and the ladder is increasing
    lad = dense_ladder(0, 1, 2e-4)
    assert len(lad) == 5001
    assert all(math.isfinite(b) and b >= 0 for b in lad) and lad == sorted(set(lad))


def test_expand_ladder_list_refuses_bad_betas():
    with pytest.raises(ConfigError, match=r"betas must be finite and >= 0, got \[-1\.0\]"):
        expand_ladder([0, -1])
    with pytest.raises(ConfigError, match=r"betas must be finite and >= 0"):
        expand_ladder([0, NAN])
    with pytest.raises(ConfigError, match="more than the limit"):
        expand_ladder(list(range(MAX_RUNGS + 1)))
