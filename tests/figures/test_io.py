"""save_figure: both formats, atomic replace, byte-stable output."""

import hashlib

import pytest
import synthetic as syn

from rdabs.figures import figure1, figure2, save_figure


def _digest(path):
    return hashlib.sha256(path.read_bytes()).hexdigest()


def test_bytes_are_stable_across_builds(mdps, tmp_path):
    """The same inputs built twice (fresh figures) give byte-identical PDF and PNG files."""
    digests = []
    for k in range(2):
        panels = [syn.make_panel("doorkey", mdps["doorkey"])]
        save_figure(figure1(panels), tmp_path / f"a{k}", dpi=100)
        save_figure(figure2(*syn.make_sysadmin(range(2, 5))), tmp_path / f"b{k}", dpi=100)
        digests.append([_digest(tmp_path / f"{s}{k}.{ext}") for s in "ab" for ext in ("pdf", "png")])
    assert digests[0] == digests[1]
    pdf = (tmp_path / "a0.pdf").read_bytes()
    assert b"CreationDate" not in pdf
    assert b"Software" not in (tmp_path / "a0.png").read_bytes()


def test_overwrite_is_atomic_and_leaves_no_temp(tmp_path, mdps):
    fig = figure2(*syn.make_sysadmin(range(2, 4)))
    target = tmp_path / "out" / "fig"
    save_figure(fig, target, dpi=50)
    first = (tmp_path / "out" / "fig.png").stat().st_ino
    save_figure(fig, target, dpi=50)
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["fig.pdf", "fig.png"]
    assert (tmp_path / "out" / "fig.png").stat().st_ino != first  # replaced by rename, not rewritten in place


def test_failed_write_leaves_old_file_and_no_temp(tmp_path):
    fig = figure2(*syn.make_sysadmin(range(2, 4)))
    save_figure(fig, tmp_path / "fig", formats=("png",), dpi=50)
    before = (tmp_path / "fig.png").read_bytes()

    class Boom(Exception):
        pass

    def explode(*a, **k):
        raise Boom()

    fig.savefig = explode
    with pytest.raises(Boom):
        save_figure(fig, tmp_path / "fig", formats=("png",), dpi=50)
    assert (tmp_path / "fig.png").read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["fig.png"]


def test_bad_arguments(tmp_path):
    fig = figure2(None, None, None)
    with pytest.raises(ValueError, match="suffix"):
        save_figure(fig, tmp_path / "fig.pdf")
    with pytest.raises(ValueError, match="formats"):
        save_figure(fig, tmp_path / "fig", formats=("svg",))


def test_permissions_follow_umask(tmp_path):
    fig = figure2(None, None, None)
    save_figure(fig, tmp_path / "fig", formats=("png",), dpi=50)
    ref = tmp_path / "ref.txt"
    ref.write_text("x")
    assert (tmp_path / "fig.png").stat().st_mode & 0o777 == ref.stat().st_mode & 0o777
