"""The PRISM source (stormpy): the SysAdmin ring against its builder, disabled actions, errors."""

import re
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rdabs.domains import build, from_prism
from rdabs.domains.labels import grid_cell
from rdabs.domains.sysadmin import sysadmin_ring_prism

ROOT = Path(__file__).resolve().parents[2]
COMMITTED = ROOT / "examples" / "prism" / "sysadmin_ring_n3.nm"


def _write(tmp_path, text, name="m.nm"):
    p = tmp_path / name
    p.write_text(text)
    return p


def _builder_order(m, n):
    """Index in the builder's state order (bit i = machine i) of each PRISM state."""
    out = []
    for lab in m.state_labels:
        vals = dict(kv.split("=") for kv in lab.split(","))
        out.append(sum(int(vals[f"x{i}"]) << i for i in range(n)))
    return out


def test_committed_model_is_the_generator_output():
    assert COMMITTED.read_text() == sysadmin_ring_prism(3)


@pytest.mark.parametrize("n", [3, 4])
def test_sysadmin_ring_equals_builder(tmp_path, n):
    path = COMMITTED if n == 3 else _write(tmp_path, sysadmin_ring_prism(n))
    m = from_prism.build({"path": str(path)}, name=f"sysadmin_prism_n{n}", gamma=0.95)
    ref = build("sysadmin", n=n)
    assert m.P.shape == ref.P.shape and m.action_names == ref.action_names
    perm = _builder_order(m, n)
    assert sorted(perm) == list(range(2**n))
    assert [ref.state_labels[k] for k in perm] == [
        "".join(lab.split(",")[i][-1] for i in range(n)) for lab in m.state_labels
    ]
    P = ref.P[np.ix_(perm, range(n + 1), perm)]
    np.testing.assert_allclose(m.P, P, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(m.R, ref.R[perm])  # bit for bit
    assert m.enabled.all() and m.meta["disabled_pairs"] == 0 and m.meta["reward"] == "reward"
    assert m.state_labels[m.meta["initial_states"][0]] == ",".join(f"x{i}=1" for i in range(n))


def test_single_rounded_reward_would_not_match(tmp_path):
    """Why the ring splits its reward: one rational k/N - c, rounded once, differs from the builder."""
    text = sysadmin_ring_prism(3)
    body = text.split('rewards "reward"')[0]
    text = body + 'rewards "reward"\n  [noop] true : (x0 + x1 + x2) / N;\n'
    text += "".join(f"  [reboot{j}] true : (x0 + x1 + x2) / N - c_reboot;\n" for j in range(3)) + "endrewards\n"
    m = from_prism.build({"path": str(_write(tmp_path, text))}, name="s", gamma=0.95)
    ref = build("sysadmin", n=3)
    perm = _builder_order(m, 3)
    differ = m.R != ref.R[perm]
    # exactly the reboot pairs with k = 1 or 2 machines up: fl(k/3 - 1/5) != fl(fl(k/3) - fl(0.2))
    k = np.array([sum(int(kv[-1]) for kv in lab.split(",")) for lab in m.state_labels])
    expect = np.zeros_like(differ)
    expect[np.isin(k, (1, 2)), 1:] = True
    np.testing.assert_array_equal(differ, expect)
    np.testing.assert_allclose(m.R, ref.R[perm], rtol=0, atol=1e-15)


TINY = """mdp
module m
  s : [0..2] init 0;
  [go]   s=0 -> 0.5 : (s'=1) + 0.5 : (s'=2);
  [stay] s=0 -> (s'=0);
  [go]   s=1 -> (s'=2);
  [back] s=1 -> (s'=0);
  [back] s=2 -> (s'=0);
endmodule
rewards "r"
  s=0 : 1;
  [go] s=1 : 3;
  [back] true : -1;
endrewards
"""


def _value_iteration(P, R, gamma, enabled, tol=1e-13):
    V = np.zeros(P.shape[0])
    while True:
        Q = R + gamma * P @ V
        V2 = np.where(enabled, Q, -np.inf).max(axis=1)
        if np.abs(V2 - V).max() < tol:
            return V2
        V = V2


def test_disabled_actions_mask_and_self_loops(tmp_path):
    m = from_prism.build({"path": str(_write(tmp_path, TINY))}, name="tiny", gamma=0.9)
    assert m.action_names == ("go", "stay", "back")  # order of first appearance
    assert m.state_labels == ("s=0", "s=1", "s=2")
    np.testing.assert_array_equal(m.enabled, [[True, True, False], [True, False, True], [False, False, True]])
    # enabled pairs, by hand: state reward of s=0 is 1 on every choice; [go] at s=1 pays 3; [back] pays -1
    assert m.R[0, 0] == 1.0 and m.R[0, 1] == 1.0 and m.R[1, 0] == 3.0 and m.R[1, 2] == -1.0 and m.R[2, 2] == -1.0
    np.testing.assert_array_equal(m.P[0, 0], [0.0, 0.5, 0.5])
    # disabled pairs: self-loops with the minimum enabled reward (-1)
    for s, a in ((0, 2), (1, 1), (2, 0), (2, 1)):
        assert m.P[s, a, s] == 1.0 and m.R[s, a] == -1.0
    assert m.meta["disabled_pairs"] == 4 and m.meta["disabled_reward"] == -1.0
    # never strictly better: V* with the completed pairs equals V* over the enabled ones only
    V_all = _value_iteration(m.P, m.R, m.gamma, np.ones_like(m.enabled))
    V_enabled = _value_iteration(m.P, m.R, m.gamma, m.enabled)
    np.testing.assert_allclose(V_all, V_enabled, rtol=0, atol=1e-10)
    Q = m.R + m.gamma * m.P @ V_enabled
    assert (Q[~m.enabled] <= V_enabled[np.nonzero(~m.enabled)[0]] + 1e-12).all()


@settings(max_examples=60, deadline=None)
@given(st.integers(1, 5), st.integers(1, 4), st.floats(0.0, 0.99), st.data())
def test_completion_never_strictly_better(S, A, gamma, data):
    rng = np.random.default_rng(data.draw(st.integers(0, 2**32 - 1)))
    P = rng.dirichlet(np.ones(S), size=(S, A))
    R = rng.normal(size=(S, A)).round(1)
    enabled = rng.random((S, A)) < 0.5
    enabled[np.arange(S), rng.integers(0, A, size=S)] = True
    P2, R2, r_min = from_prism.complete_disabled(P, R, enabled)
    assert r_min == R[enabled].min()
    np.testing.assert_array_equal(P2[enabled], P[enabled])
    V_enabled = _value_iteration(P, R, gamma, enabled)
    V_all = _value_iteration(P2, R2, gamma, np.ones_like(enabled))
    np.testing.assert_allclose(V_all, V_enabled, rtol=0, atol=1e-9)
    # a completion with a larger reward is strictly better where an action is disabled
    has_disabled = (~enabled).any(axis=1)
    if has_disabled.any():
        R3 = np.where(enabled, R, R.max() + 1.0)
        V3 = _value_iteration(P2, R3, gamma, np.ones_like(enabled))
        assert (V3[has_disabled] > V_enabled[has_disabled] + 1e-9).all()


def test_disabled_actions_error(tmp_path):
    with pytest.raises(
        ValueError, match=r"domain 'tiny', file .*m.nm.*state 's=0' does not enable action\(s\) \['back'\]"
    ):
        from_prism.build({"path": str(_write(tmp_path, TINY)), "disabled_actions": "error"}, name="tiny", gamma=0.9)


def test_unlabelled_nondeterminism_error(tmp_path):
    text = "mdp\nmodule m\n  s : [0..1] init 0;\n  [] s=0 -> (s'=1);\n  [go] s=0 -> (s'=0);\n  [go] s=1 -> (s'=1);\nendmodule\n"
    p = _write(tmp_path, text)
    assert from_prism.check({"path": str(p)}) == [
        f"file '{p}': the model has no reward structure (rewards ... endrewards)"
    ]
    text += 'rewards "r"\n  true : 1;\nendrewards\n'
    p = _write(tmp_path, text)
    assert from_prism.check({"path": str(p)}) == []  # only building finds it
    with pytest.raises(
        ValueError,
        match=re.escape(
            "state 's=0': unlabelled nondeterminism: an unlabelled choice [] next to 1 other choice(s) (the state's choices are labelled ['[]', 'go'])"
        ),
    ):
        from_prism.build({"path": str(p)}, name="u", gamma=0.9)


def test_duplicate_label_error(tmp_path):
    text = "mdp\nmodule m\n  s : [0..1] init 0;\n  [go] s=0 -> (s'=1);\n  [go] s=0 -> (s'=0);\n  [go] s=1 -> (s'=1);\nendmodule\n"
    text += 'rewards "r"\n  true : 1;\nendrewards\n'
    with pytest.raises(ValueError, match="state 's=0': two choices carry the same label 'go'"):
        from_prism.build({"path": str(_write(tmp_path, text))}, name="d", gamma=0.9)


def test_sole_unlabelled_choice_and_deadlock(tmp_path):
    text = "mdp\nmodule m\n  s : [0..2] init 0;\n  [] s=0 -> (s'=1);\n  [go] s=1 -> 0.25 : (s'=2) + 0.75 : (s'=1);\nendmodule\n"
    text += 'rewards "r"\n  true : 2;\n  [go] true : 1;\nendrewards\n'
    p = _write(tmp_path, text)
    m = from_prism.build({"path": str(p)}, name="d", gamma=0.9)
    assert m.action_names == ("[]", "go") and m.meta["deadlock_states"] == [2]
    np.testing.assert_array_equal(m.enabled, [[True, False], [False, True], [True, True]])
    assert m.P[2, 0, 2] == m.P[2, 1, 2] == 1.0 and (m.R[2] == 0.0).all()  # absorbing, reward 0
    assert m.R[0, 0] == 2.0 and m.R[1, 1] == 3.0 and m.P[1, 1, 2] == 0.25
    assert m.P[0, 1, 0] == 1.0 and m.R[0, 1] == 0.0  # disabled: self-loop with r_min = 0 (the deadlock's)
    with pytest.raises(ValueError, match=r"1 deadlock state\(s\) \(no enabled command\), first 's=2'"):
        from_prism.build({"path": str(p), "deadlocks": "error"}, name="d", gamma=0.9)


def test_constants_and_exact_rounding(tmp_path):
    text = "mdp\nconst double p;\nconst int K;\nmodule m\n  s : [0..K] init 0;\n  [a] s<K -> p : (s'=s+1) + 1-p : (s'=s);\n  [a] s=K -> (s'=0);\nendmodule\n"
    text += 'rewards "r"\n  [a] s=K : 1;\nendrewards\n'
    p = _write(tmp_path, text)
    m = from_prism.build({"path": str(p), "constants": {"p": 0.4, "K": 3}}, name="c", gamma=0.9)
    assert m.n_states == 4 and m.meta["constants"] == {"p": 0.4, "K": 3}
    assert (
        m.P[0, 0, 1] == 0.4 and m.P[0, 0, 0] == 0.6
    )  # rounded to nearest (stormpy's float build gives 0.39999999999999997)
    assert m.R[3, 0] == 1.0 and m.R[0, 0] == 0.0


def test_grid_labels(tmp_path):
    text = "mdp\nmodule g\n  row : [0..1] init 0;\n  col : [0..2] init 0;\n"
    text += "  [right] col<2 -> (col'=col+1);\n  [down] row<1 -> (row'=row+1);\n  [reset] row=1 & col=2 -> (row'=0) & (col'=0);\nendmodule\n"
    text += 'rewards "r"\n  [reset] true : 1;\nendrewards\n'
    m = from_prism.build({"path": str(_write(tmp_path, text))}, name="g", gamma=0.9)
    assert m.meta["grid_shape"] == [2, 3]
    for lab in m.state_labels:
        vals = dict(kv.split("=") for kv in lab.split("/")[1].split(","))
        assert grid_cell(lab) == (int(vals["row"]), int(vals["col"]))


@pytest.mark.parametrize("model", ["slipgrid.nm", "maze_2.nm"])
def test_stormpy_examples(model):
    spec = {"path": f"stormpy-examples:{model}"}
    assert from_prism.resolve_path(spec["path"]) == from_prism.stormpy_examples_dir() / model
    assert from_prism.check(spec) == []
    m = from_prism.build(spec, name=model[:-3], gamma=0.9)
    assert m.meta["path"] == spec["path"] and len(m.meta["sha256"]) == 64
    assert m.enabled.any(axis=1).all() and m.meta["disabled_pairs"] == int((~m.enabled).sum()) > 0
    if model == "slipgrid.nm":
        assert m.n_states == 16 and m.action_names == ("north", "south", "east", "west")
        assert m.meta["prism_labels"]["goal"] == [m.state_labels.index("x=4,y=4")]
    else:
        assert m.action_names[0] == "[]" and m.n_states == 15


@pytest.mark.parametrize(
    "text,spec,match",
    [
        (
            "mdp\nmodule m\n x : [0..1] init 0;\n [a] x=0 -> (x'=1)\nendmodule\n",
            {},
            r"PRISM parse error: .*Parsing error at 5:1",
        ),
        (
            "dtmc\nmodule m\n x : [0..1] init 0;\n [] true -> (x'=1-x);\nendmodule\nrewards\n true : 1;\nendrewards\n",
            {},
            "model type dtmc; expected mdp",
        ),
        (
            "mdp\nconst int K;\nmodule m\n x : [0..K] init 0;\n [a] true -> (x'=0);\nendmodule\nrewards\n true : 1;\nendrewards\n",
            {},
            r"undefined constant\(s\) \['K'\] must be given",
        ),
        (
            "mdp\nconst int K = 2;\nmodule m\n x : [0..K] init 0;\n [a] true -> (x'=0);\nendmodule\nrewards\n true : 1;\nendrewards\n",
            {"constants": {"K": 3}},
            "constant 'K' is defined in the file",
        ),
        (
            "mdp\nconst int K;\nmodule m\n x : [0..K] init 0;\n [a] true -> (x'=0);\nendmodule\nrewards\n true : 1;\nendrewards\n",
            {"constants": {"K": 3, "J": 1}},
            "unknown constant 'J'",
        ),
        (
            "mdp\nconst int K;\nmodule m\n x : [0..K] init 0;\n [a] true -> (x'=0);\nendmodule\nrewards\n true : 1;\nendrewards\n",
            {"constants": {"K": 2.5}},
            "constant 'K' of type int cannot take the value 2.5",
        ),
        (
            'mdp\nmodule m\n x : [0..1] init 0;\n [a] true -> (x\'=0);\nendmodule\nrewards "a"\n true : 1;\nendrewards\nrewards "b"\n true : 2;\nendrewards\n',
            {},
            r"2 reward structures \['a', 'b'\]: name one under 'reward'",
        ),
        (
            'mdp\nmodule m\n x : [0..1] init 0;\n [a] true -> (x\'=0);\nendmodule\nrewards "a"\n true : 1;\nendrewards\n',
            {"reward": "cost"},
            r"unknown reward structure 'cost'; the model has \['a'\]",
        ),
    ],
)
def test_check_finds_problems(tmp_path, text, spec, match):
    p = _write(tmp_path, text)
    problems = from_prism.check({"path": str(p), **spec})
    assert len(problems) == 1 and re.search(match, problems[0]) and str(p) in problems[0], problems
    with pytest.raises(ValueError, match=f"domain 'mine', file '{re.escape(str(p))}': .*{match}"):
        from_prism.build({"path": str(p), **spec}, name="mine", gamma=0.9)


@pytest.mark.parametrize(
    "spec,match",
    [
        ({"path": "/no/such/model.nm"}, "file '/no/such/model.nm': does not exist"),
        ({"path": "stormpy-examples:nothere.nm"}, "nothere.nm': does not exist"),
        ({"path": "m.nm", "constant": {}}, r"unknown key\(s\) 'constant'"),
        (
            {"path": "m.nm", "disabled_actions": "drop"},
            "'drop' is not allowed; allowed values: \\['self_loop_min_reward', 'error'\\]",
        ),
        ({"path": "m.nm", "constants": {"K": "3"}}, "constants.K: '3' is not of type"),
    ],
)
def test_check_spec(spec, match):
    problems = from_prism.check(spec)
    assert len(problems) == 1 and re.search(match, problems[0]), problems


def test_build_time_errors(tmp_path):
    text = "mdp\nmodule m\n x : [0..1] init 0;\n [a] true -> (x'=x+1);\nendmodule\nrewards\n true : 1;\nendrewards\n"
    p = _write(tmp_path, text)
    assert from_prism.check({"path": str(p)}) == []
    with pytest.raises(
        ValueError, match=f"domain 'mine', file '{re.escape(str(p))}': stormpy could not build the model: .*x"
    ):
        from_prism.build({"path": str(p)}, name="mine", gamma=0.9)
    with pytest.raises(ValueError, match="gamma is required"):
        from_prism.build({"path": str(COMMITTED)}, name="mine", gamma=None)


def test_expected_reward_combination():
    from fractions import Fraction as F

    assert from_prism.expected_reward(F(1, 3), F(-1, 5), None) == 1 / 3 + -0.2
    assert from_prism.expected_reward(None, None, [(F(1, 4), F(4)), (F(3, 4), F(8))]) == 7.0
    assert from_prism.expected_reward(F(1), None, [(F(1, 3), F(1)), (F(2, 3), F(0))]) == 1.0 + 1 / 3
    assert from_prism.expected_reward(None, None, None) == 0.0


class _StormRational:
    """Stands in for a stormpy rational: ``str`` gives ``num/den`` or ``num``."""

    def __init__(self, f):
        self.text = str(f.numerator) if f.denominator == 1 else f"{f.numerator}/{f.denominator}"

    def __str__(self):
        return self.text


@given(st.fractions())
def test_rationals_round_to_nearest(f):
    assert from_prism._float(_StormRational(f)) == float(f)
    assert from_prism._frac(_StormRational(f)) == f
