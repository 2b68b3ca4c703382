"""``rdabs export`` and :mod:`rdabs.export`: the files hold exactly what the artifacts hold (read
back and compared with the artifacts read directly), the quotient map is the planted bisimulation
of models with copied states, the abstract MDPs are Definition 1's (against the package's dense
implementation, an independent loop over the definitions and the certificate's deformed
operator), and Storm loads the written DRN and explicit files and finds the same optimal values."""

from __future__ import annotations

import csv

import numpy as np
import pytest
import scipy.sparse as sp
import stormpy
import stormpy.io
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from runner_tree import DOMAIN, make_tree

from rdabs import export as ex
from rdabs.__main__ import main
from rdabs.formats import read_drn, read_explicit, write_drn, write_explicit
from rdabs.model import MDP
from rdabs.plan import deformed_operator, deterministic_abstraction, soft_abstract_mdp
from rdabs.quotient import canonical_labels, quotient
from rdabs.store import load_mdp, read_artifact, read_metric

VARIANT = "exact"
SETTINGS = settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])


@pytest.fixture(scope="module")
def tree(tmp_path_factory):
    """The quick config's SysAdmin N = 2 under ``exact``, written by the stage runners."""
    folder = tmp_path_factory.mktemp("tree")
    make_tree(folder, variant=VARIANT)
    return folder / "results" / VARIANT / DOMAIN


def _fits(tree):
    return sorted((tree / "rd" / "fixed").glob("beta=*.h5"))


def _read_csv(path) -> dict[str, list[str]]:
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    return {c: [r[i] for r in rows[1:]] for i, c in enumerate(rows[0])}


def _ints(col):
    return np.array([int(v) for v in col], dtype=np.int64)


def _floats(col):
    return np.array([float(v) for v in col])


# ------------------------------------------------------------------------------------------------
# models built in the tests
# ------------------------------------------------------------------------------------------------


def _choice_mdp(rng, S, A, *, full=False, n_successors=None, reward_levels=None) -> MDP:
    """A random MDP on the choice layout: each state enables a random non-empty label set (all of
    them with ``full``), Dirichlet laws on ``n_successors`` random successors."""
    rows, ca, rg = [], [], [0]
    for _ in range(S):
        en = np.arange(A) if full else np.flatnonzero(rng.random(A) < 0.6)
        if en.size == 0:
            en = np.array([rng.integers(A)])
        for a in en:
            k = S if n_successors is None else min(S, n_successors)
            row = np.zeros(S)
            row[rng.choice(S, k, replace=False)] = rng.dirichlet(np.ones(k))
            rows.append(row)
            ca.append(a)
        rg.append(rg[-1] + en.size)
    n = len(rows)
    R = rng.random(n) if reward_levels is None else rng.integers(0, reward_levels, n).astype(float)
    return MDP(
        "random",
        sp.csr_array(np.array(rows)),
        R,
        0.9,
        tuple(f"s{s}" for s in range(S)),
        tuple(f"a{a}" for a in range(A)),
        row_groups=np.array(rg),
        choice_action=np.array(ca),
    )


def _random_abstraction(rng, n, K):
    """A soft encoder ``(n, K)`` with some exact zeros, a decoder of ``K`` choice indices."""
    enc = rng.dirichlet(np.full(K, 0.5), size=n)
    enc[rng.random((n, K)) < 0.3] = 0.0
    enc[np.arange(n), rng.integers(0, K, n)] += 0.1
    enc /= enc.sum(axis=1, keepdims=True)
    return enc, rng.integers(0, n, K)


def _projection_by_loops(mdp, enc, dec):
    """``(reps, nu_S)`` from the definition, one state and one code at a time."""
    rg = mdp.row_groups
    state_of = np.searchsorted(rg, np.arange(mdp.n_choices), side="right") - 1
    reps = sorted({int(state_of[x]) for x in dec})
    nu_S = np.zeros((mdp.n_states, len(reps)))
    for s in range(mdp.n_states):
        k = rg[s + 1] - rg[s]
        for x in range(rg[s], rg[s + 1]):
            for z in range(dec.size):
                nu_S[s, reps.index(int(state_of[dec[z]]))] += enc[x, z] / k
    return np.array(reps), nu_S


def _hard_by_loops(nu_S):
    """The most probable abstract state of each state, ties within a relative 1e-12 to the lowest."""
    out = []
    for row in nu_S:
        best = row.max()
        out.append(min(j for j, p in enumerate(row) if p >= best * (1 - 1e-12)))
    return np.array(out)


def _abstract_by_loops(mdp, reps, nu_S):
    """``(row_groups, P (n_u, m) dense, R)`` of eqs. (4)-(5) with the actions kept."""
    rg, P = mdp.row_groups, mdp.dense_P()
    rows, R, out_rg = [], [], [0]
    for u in reps:
        for x in range(rg[u], rg[u + 1]):
            rows.append([sum(P[x, t] * nu_S[t, v] for t in range(mdp.n_states)) for v in range(len(reps))])
            R.append(mdp.R[x])
        out_rg.append(out_rg[-1] + rg[u + 1] - rg[u])
    return np.array(out_rg), np.array(rows), np.array(R)


# ------------------------------------------------------------------------------------------------
# the quotient map
# ------------------------------------------------------------------------------------------------


def test_quotient_files_hold_the_quotient_of_the_mdp_artifact(tree, tmp_path):
    mdp = load_mdp(tree / "mdp.h5")
    q = quotient(mdp.row_groups, mdp.choice_action, mdp.P, mdp.R)
    ex.export_path(tree / "mdp.h5", tmp_path / "csv", fmt="csv")
    ex.export_path(tree / "mdp.h5", tmp_path / "npz", fmt="npz")
    base = tmp_path / "csv" / VARIANT / DOMAIN
    states = _read_csv(base / "quotient_states.csv")
    choices = _read_csv(base / "quotient_choices.csv")
    assert np.array_equal(_ints(states["state"]), np.arange(mdp.n_states))
    assert states["label"] == list(mdp.state_labels)
    assert np.array_equal(_ints(states["class"]), q.state_class)
    assert np.array_equal(_ints(states["representative_state"]), q.representative_state[q.state_class])
    assert np.array_equal(_ints(choices["quotient_choice"]), q.choice_class)
    assert choices["action"] == [mdp.action_names[a] for a in mdp.choice_action]
    assert np.array_equal(_ints(choices["class"]), q.state_class[_ints(choices["state"])])
    with np.load(tmp_path / "npz" / VARIANT / DOMAIN / "quotient.npz") as z:
        assert np.array_equal(z["states/class"], q.state_class)
        assert np.array_equal(z["choices/quotient_choice"], q.choice_class)
        assert list(z["choices/action"]) == choices["action"]
        P_q = sp.csr_array((z["quotient_mdp/P_data"], z["quotient_mdp/P_indices"], z["quotient_mdp/P_indptr"]))
        assert np.array_equal(P_q.toarray(), q.P.toarray())
        assert np.array_equal(z["quotient_mdp/R"], q.R)


def _planted(seed):
    """A random base model and copies of its states, the mass on each base state split at random
    among its copies: states are bisimilar iff they copy the same base state (continuous random
    rewards and laws make the base states pairwise non-bisimilar). Returns the MDP and the planted
    base state of every state."""
    rng = np.random.default_rng(seed)
    base = _choice_mdp(rng, int(rng.integers(2, 7)), 3)
    S0 = base.n_states
    copies = rng.integers(1, 4, S0)
    k = rng.permutation(np.repeat(np.arange(S0), copies))
    members = [np.flatnonzero(k == j) for j in range(S0)]
    P0, rg0 = base.dense_P(), base.row_groups
    rows, R, ca, rg = [], [], [], [0]
    for s in range(k.size):
        for x in range(rg0[k[s]], rg0[k[s] + 1]):
            row = np.zeros(k.size)
            for j in range(S0):
                row[members[j]] = P0[x, j] * rng.dirichlet(np.ones(members[j].size))
            rows.append(row)
            R.append(base.R[x])
            ca.append(base.choice_action[x])
        rg.append(rg[-1] + rg0[k[s] + 1] - rg0[k[s]])
    mdp = MDP(
        "planted",
        sp.csr_array(np.array(rows)),
        np.array(R),
        0.9,
        tuple(f"s{s}" for s in range(k.size)),
        base.action_names,
        row_groups=np.array(rg),
        choice_action=np.array(ca),
    )
    return mdp, k


@pytest.mark.parametrize("seed", range(8))
def test_the_quotient_map_is_the_planted_bisimulation(seed):
    mdp, planted = _planted(seed)
    t = ex.quotient_tables(mdp, ex.quotient_of(mdp))
    cls = t["states"]["class"]
    assert np.array_equal(cls, canonical_labels(planted))  # constant exactly on the bisimilar states
    ch = t["choices"]
    # choices of bisimilar states with the same label go to the same quotient choice, others apart
    key = {(int(planted[s]), int(a)) for s, a in zip(ch["state"], mdp.choice_action, strict=True)}
    assert np.unique(ch["quotient_choice"]).size == len(key)
    for s, a, qc in zip(ch["state"], mdp.choice_action, ch["quotient_choice"], strict=True):
        same = (planted[ch["state"]] == planted[s]) & (mdp.choice_action == a)
        assert np.all(ch["quotient_choice"][same] == qc)
    assert np.array_equal(ch["class"], cls[ch["state"]])
    # every representative is a member of its own class
    reps = t["states"]["representative_state"]
    assert np.array_equal(cls[reps], cls)


# ------------------------------------------------------------------------------------------------
# an abstraction
# ------------------------------------------------------------------------------------------------


def test_abstraction_files_hold_the_rd_artifact(tree, tmp_path):
    mdp = load_mdp(tree / "mdp.h5")
    for path in _fits(tree):
        fit = read_artifact(path)
        enc, dec = fit["encoder"], fit["decoder"]
        written = ex.export_path(path, tmp_path, fmt="csv")
        sub = tmp_path / VARIANT / DOMAIN / "rd" / "fixed" / path.stem
        assert str(sub / "abstraction_encoder.csv") in written
        e = _read_csv(sub / "abstraction_encoder.csv")
        dense = np.zeros_like(enc)
        dense[_ints(e["choice"]), _ints(e["code"])] = _floats(e["probability"])
        assert np.array_equal(dense, enc)  # exactly the nonzeros, bit for bit
        assert len(e["choice"]) == np.count_nonzero(enc)
        codes = _read_csv(sub / "abstraction_codes.csv")
        assert np.array_equal(_ints(codes["choice"]), dec)
        assert np.array_equal(_floats(codes["marginal"]), fit["marginal"])
        reps, nu_S = _projection_by_loops(mdp, enc, dec)
        proj = _read_csv(sub / "abstraction_state_projection.csv")
        got = np.zeros_like(nu_S)
        got[_ints(proj["state"]), _ints(proj["abstract_state"])] = _floats(proj["probability"])
        assert np.allclose(got, nu_S, rtol=0, atol=1e-15)
        members = _read_csv(sub / "abstraction_members.csv")
        hard = _hard_by_loops(nu_S)
        assert np.array_equal(_ints(members["abstract_state"]), hard)
        assert np.array_equal(_ints(members["representative_state"]), reps[hard])
        abstract = _read_csv(sub / "abstraction_abstract_states.csv")
        assert np.array_equal(_ints(abstract["representative_state"]), reps)
        assert np.array_equal(_ints(abstract["members"]), np.bincount(hard, minlength=reps.size))
        assert np.array_equal(_ints(codes["abstract_state"]), np.searchsorted(reps, _ints(codes["state"])))


def test_the_encoder_table_keeps_the_entries_above_the_threshold():
    enc = np.array([[0.5, 0.5, 0.0], [1e-3, 0.998, 1e-3], [0.0, 0.0, 1.0]])
    t = ex.encoder_table(enc, threshold=1e-3)
    assert list(zip(t["choice"], t["code"], strict=True)) == [(0, 0), (0, 1), (1, 1), (2, 2)]  # strict
    assert len(ex.encoder_table(enc)["choice"]) == 6  # exactly the nonzeros
    with pytest.raises(ValueError, match="threshold"):
        ex.encoder_table(enc, threshold=-1)


def test_the_hard_assignment_breaks_ties_to_the_lowest_abstract_state():
    # one state with two choices, each sent to a different code: the abstract states tie at 1/2
    mdp = MDP("tie", sp.csr_array(np.eye(2)[[0, 1, 1, 0]]), np.zeros(4), 0.9, ("a", "b"), ("l", "r"))
    enc = np.array([[1.0, 0.0], [0.0, 1.0], [0.0, 1.0], [1.0, 0.0]])
    for dec in ([0, 2], [2, 0]):
        reps, member_of = ex.hard_assignment(enc, np.array(dec), mdp.row_groups)
        assert list(reps) == [0, 1] and list(member_of) == [0, 0]


# ------------------------------------------------------------------------------------------------
# the abstract MDPs
# ------------------------------------------------------------------------------------------------


@SETTINGS
@given(seed=st.integers(0, 2**32 - 1), S=st.integers(1, 7), A=st.integers(1, 3), K=st.integers(1, 6))
def test_the_abstract_mdps_follow_the_definition_on_the_choice_layout(seed, S, A, K):
    rng = np.random.default_rng(seed)
    mdp = _choice_mdp(rng, S, A, n_successors=3)
    enc, dec = _random_abstraction(rng, mdp.n_choices, K)
    reps, nu_S = _projection_by_loops(mdp, enc, dec)
    hard = np.eye(reps.size)[_hard_by_loops(nu_S)]
    for kind, state_map in (("soft", nu_S), ("hard", hard)):
        a = ex.abstract_mdp(mdp, enc, dec, kind=kind)
        rg, P, R = _abstract_by_loops(mdp, reps, state_map)
        assert np.array_equal(a.rep_states, reps)
        assert np.array_equal(a.row_groups, rg)
        assert np.allclose(a.P.toarray(), P, rtol=0, atol=1e-14)
        assert np.array_equal(a.R, R)
        assert np.array_equal(mdp.choice_action[a.choice_origin], a.choice_action)
        # the soft model's Bellman operator is the certificate's deformed operator Tdag = L T Gamma
        if kind == "soft":
            eta_S = np.eye(mdp.n_states)[reps]
            V = rng.normal(size=reps.size)
            mine = np.maximum.reduceat(a.R + a.gamma * (a.P @ V), a.row_groups[:-1])
            theirs = deformed_operator(mdp.P, mdp.R, mdp.gamma, nu_S, eta_S, V, row_groups=mdp.row_groups)
            assert np.allclose(mine, theirs, rtol=0, atol=1e-12)


@SETTINGS
@given(seed=st.integers(0, 2**32 - 1), S=st.integers(1, 6), A=st.integers(1, 3), K=st.integers(1, 6))
def test_in_the_full_layout_the_abstract_mdps_are_definition_1s(seed, S, A, K):
    """Against :func:`rdabs.plan.soft_abstract_mdp` (Definition 1, dense) with the actions kept."""
    rng = np.random.default_rng(seed)
    mdp = _choice_mdp(rng, S, A, full=True)
    enc, dec = _random_abstraction(rng, mdp.n_choices, K)
    soft = ex.abstract_mdp(mdp, enc, dec, kind="soft")
    hard = ex.abstract_mdp(mdp, enc, dec, kind="hard")
    m = soft.n_states
    nu_S = soft.state_map.toarray()
    eye_A = np.broadcast_to(np.eye(A), (S, A, A))
    ref = soft_abstract_mdp(
        mdp.P,
        mdp.R,
        mdp.gamma,
        row_groups=mdp.row_groups,
        nu_S=nu_S,
        nu_A=eye_A,
        eta_S=np.eye(S)[soft.rep_states],
        eta_A=np.broadcast_to(np.eye(A), (m, A, A)),
    )
    assert np.allclose(soft.P.toarray().reshape(m, A, m), ref.Pbar, rtol=0, atol=1e-14)
    assert np.allclose(soft.R.reshape(m, A), ref.rbar, rtol=0, atol=1e-14)
    _, member_of = ex.hard_assignment(enc, dec, mdp.row_groups)
    det = deterministic_abstraction(
        member_of, np.tile(np.arange(A), (S, 1)), soft.rep_states, np.tile(np.arange(A), (m, 1)), S, A, m, A
    )
    ref = soft_abstract_mdp(
        mdp.P,
        mdp.R,
        mdp.gamma,
        row_groups=mdp.row_groups,
        **dict(zip(("nu_S", "nu_A", "eta_S", "eta_A"), det, strict=True)),
    )
    assert np.allclose(hard.P.toarray().reshape(m, A, m), ref.Pbar, rtol=0, atol=1e-14)
    assert np.array_equal(hard.R.reshape(m, A), ref.rbar)


def _storm_discounted(model, gamma, precision=1e-12) -> np.ndarray:
    env = stormpy.Environment()
    env.solver().min_max().precision = stormpy.Rational(precision)
    prop = stormpy.parse_properties(f"Rmax=? [ Cdiscount={gamma!r} ]")[0]
    res = stormpy.model_checking(model, prop, only_initial_states=False, environment=env)
    return np.array(res.get_value_vector())


def test_storm_loads_the_exported_drn_and_finds_the_abstract_values(tree, tmp_path):
    mdp = load_mdp(tree / "mdp.h5")
    for path in _fits(tree):
        ex.export_path(path, tmp_path, fmt="npz")
        fit = read_artifact(path)
        sub = tmp_path / VARIANT / DOMAIN / "rd" / "fixed" / path.stem
        for kind in ("soft", "hard"):
            a = ex.abstract_mdp(mdp, fit["encoder"], fit["decoder"], kind=kind)
            V, _ = ex.abstract_values(a)
            options = stormpy.io.DirectEncodingParserOptions()
            options.build_choice_labeling = True
            sm = stormpy.build_model_from_drn(str(sub / f"abstract_{kind}.drn"), options=options)
            assert (sm.nr_states, sm.nr_choices, sm.nr_transitions) == (a.n_states, a.n_choices, a.P.nnz)
            assert np.allclose(_storm_discounted(sm, mdp.gamma), V, rtol=0, atol=1e-9), (path, kind)
            # the npz holds the same model
            with np.load(sub / f"abstract_{kind}.npz") as z:
                P = sp.csr_array((z["P_data"], z["P_indices"], z["P_indptr"]), shape=(a.n_choices, a.n_states))
                assert np.array_equal(P.toarray(), a.P.toarray()) and np.array_equal(z["R"], a.R)
                assert float(z["gamma"]) == mdp.gamma
            # the PRISM explicit files read back as the same model (stormpy reads only Storm's dialect)
            m = read_explicit(
                sub / f"abstract_{kind}.tra", sub / f"abstract_{kind}.lab", (), [sub / f"abstract_{kind}.trew"]
            )
            assert np.array_equal(m.row_groups, a.row_groups)
            assert np.array_equal(m.P.toarray(), a.P.toarray())
            assert np.array_equal(m.rewards["reward"].expected(m.choice_state), a.R)
            assert read_drn(sub / f"abstract_{kind}.drn").P.nnz == a.P.nnz


def test_storm_loads_the_explicit_files_of_an_abstract_mdp_and_finds_its_values(tmp_path):
    """Storm's explicit dialect (its reward parser needs rewards >= 0: a model with rewards in [0, 1])."""
    rng = np.random.default_rng(3)
    mdp = _choice_mdp(rng, 12, 3, n_successors=4)
    enc, dec = _random_abstraction(rng, mdp.n_choices, 5)
    for kind in ("soft", "hard"):
        a = ex.abstract_mdp(mdp, enc, dec, kind=kind)
        V, _ = ex.abstract_values(a)
        out = write_explicit(ex.to_labelled_model(a, mdp.action_names), tmp_path / kind, dialect="storm")
        options = stormpy.io.ExplicitModelParserOptions()
        options.build_choice_labels = True
        sm = stormpy.build_model_from_explicit(
            str(out["tra"]), str(out["lab"]), transition_rewards=str(out["trew"][0]), options=options
        )
        assert np.allclose(_storm_discounted(sm, mdp.gamma), V, rtol=0, atol=1e-9)
        drn = write_drn(ex.to_labelled_model(a, mdp.action_names), tmp_path / f"{kind}.drn")
        assert np.allclose(_storm_discounted(stormpy.build_model_from_drn(drn), mdp.gamma), V, rtol=0, atol=1e-9)


# ------------------------------------------------------------------------------------------------
# the metric and the command line
# ------------------------------------------------------------------------------------------------


def test_the_metric_files_hold_d(tree, tmp_path, monkeypatch):
    d = read_metric(tree / "metric.h5")["d"]
    written = ex.export_path(tree / "metric.h5", tmp_path, fmt="csv", metric_csv=True)
    assert [p.rsplit("/", 1)[1] for p in written] == ["metric.npz", "metric.csv"]
    with np.load(written[0]) as z:
        assert np.array_equal(z["d"], d)
    t = _read_csv(written[1])
    assert np.array_equal(np.column_stack([_floats(t[str(y)]) for y in range(d.shape[0])]), d)
    assert ex.export_path(tree / "metric.h5", tmp_path / "b", fmt="csv") == [
        str(tmp_path / "b" / VARIANT / DOMAIN / "metric.npz")
    ]
    monkeypatch.setattr(ex, "METRIC_CSV_MAX_CHOICES", d.shape[0] - 1)
    with pytest.raises(ValueError, match="CSV is written only up to"):
        ex.export_path(tree / "metric.h5", tmp_path / "c", fmt="csv", metric_csv=True)


def test_the_command_exports_a_domain_folder(tree, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["export", str(tree), "--format", "csv", "--out", str(out)]) == 0
    base = out / VARIANT / DOMAIN
    assert (base / "quotient_states.csv").exists() and (base / "metric.npz").exists()
    for path in _fits(tree):
        sub = base / "rd" / "fixed" / path.stem
        assert (sub / "abstract_soft.drn").exists() and (sub / "abstract_hard.tra").exists()
        assert (sub / "abstraction_members.csv").exists()
    assert main(["export", str(tmp_path / "missing.h5"), "--out", str(out)]) == 2
    plan = next((tree / "plan" / "fixed").glob("*.h5"))
    assert main(["export", str(plan), "--out", str(out)]) == 2
    assert "export reads mdp, metric and rd artifacts" in capsys.readouterr().err
