"""A sweep into the directory of an older one leaves no figure it did not draw."""

from click.testing import CliRunner

from stlcontrol.cli import main
from sweep_cases import write


def test_sweep_without_figures_removes_an_older_sweeps_figures(tmp_path):
    scen = write(tmp_path)
    out = tmp_path / "out"
    args = ["sweep", str(scen), "--samples", "2", "--workers", "0", "--out", str(out)]
    res = CliRunner().invoke(main, args)
    assert res.exit_code == 0, res.output
    old = sorted(p.name for p in out.glob("*.png"))
    assert "sweep_trajectories.png" in old and len(old) >= 2
    (out / "sweep_success_gone.png").write_bytes(b"an older sweep's parameter")
    (out / "mine.png").write_bytes(b"not a sweep figure")  # not ours: kept
    res = CliRunner().invoke(main, [*args, "--no-figures"])
    assert res.exit_code == 0, res.output
    assert sorted(p.name for p in out.glob("*.png")) == ["mine.png"]
    assert "removed" in res.output and "sweep_trajectories.png" in res.output
    # With figures, a figure of a parameter this sweep does not vary is removed too.
    (out / "sweep_success_gone.png").write_bytes(b"an older sweep's parameter")
    res = CliRunner().invoke(main, args)
    assert res.exit_code == 0, res.output
    assert not (out / "sweep_success_gone.png").exists()
    assert sorted(p.name for p in out.glob("*.png")) == sorted([*old, "mine.png"])
