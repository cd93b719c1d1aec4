"""`stbphd plot`: every kind in every requested format at the requested dpi, titled with
what its curves share and N, one curve per setting, coinciding curves said; bad options are
one line and exit code 2."""

import pytest
from test_cli import stbphd
from test_report import fake_run, png_size

from stbphd_cli.commands.plot import main


def two_worlds(root, n: int = 3):
    """Jobs over filter (a, b with identical data) x world x loss."""
    j = 0
    for f in ("a", "b"):
        for world in ("ideal", "paper"):
            for loss in (0.05, 0.15):
                rows = [
                    {"filter": f, "world": world, "loss": loss, "ospa_pct": 5.0 + 50 * loss + t}
                    for t in range(n)
                ]
                fake_run(root, str(j), "", rows, f"h{j}")
                j += 1
    return root


def test_plot_writes_each_kind_in_each_format(tmp_path):
    sw = two_worlds(tmp_path / "sw")
    out = tmp_path / "figs"
    r = stbphd(
        "plot", str(sw), "--out", str(out), "--format", "png,svg", "--dpi", "60", cwd=tmp_path
    )
    assert r.returncode == 0, r.stderr
    stems = ("error_vs_time", "trajectories", "ospa_pct_atcd_pct_mean_error_cm_vs_loss")
    assert {p.name for p in out.iterdir()} == {f"{s}.{e}" for s in stems for e in ("png", "svg")}
    # 2 worlds: a row of panels each, 3 metric columns of 4.2 x 3.2 in and the legends, 60 dpi
    size = (round((3 * 4.2 + 3.6) * 60), round((2 * 3.2 + 1) * 60))
    assert png_size(out / f"{stems[2]}.png") == size
    svg = (out / f"{stems[2]}.svg").read_text()
    # a panel per world, a curve per filter; what every curve shares and N in the title
    assert "world=ideal" in svg and "world=paper" in svg
    assert "N=3 trials per point" in svg and "dynamics=point_mass" in svg
    assert "filter=a (N=3)" in svg and "filter=b (= filter=a) (N=3)" in svg
    ev = (out / "error_vs_time.svg").read_text()
    assert "filter=b, loss=0.05 (= filter=a, loss=0.05)" in ev and "N=3 trials per curve" in ev
    assert "trial 0" in (out / "trajectories.svg").read_text()


def test_plot_metric_against_a_chosen_key(tmp_path, capsys):
    sw = two_worlds(tmp_path / "sw", n=2)
    out = tmp_path / "figs"
    rc = main(
        [
            str(sw),
            "--out",
            str(out),
            "--kind",
            "metric",
            "--key",
            "filter",
            "--metric",
            "ospa_pct",
            "--format",
            "pdf",
        ]
    )
    assert rc == 0
    assert [p.name for p in out.iterdir()] == ["ospa_pct_vs_filter.pdf"]
    assert (out / "ospa_pct_vs_filter.pdf").read_bytes()[:5] == b"%PDF-"


@pytest.mark.parametrize(
    "args, says",
    [
        (["--format", "gif"], "--format gif: allowed: a comma-separated list of png, pdf, svg"),
        (["--dpi", "10"], "--dpi 10: allowed: 50 to 1200"),
        (["--kind", "bars"], "--kind bars: allowed"),
        (["--key", "colour"], "--key colour: not a key column; allowed: filter, world"),
        (["--metric", "nope"], "--metric nope: allowed: summary columns"),
    ],
)
def test_bad_plot_options_are_one_line(tmp_path, capsys, args, says):
    sw = two_worlds(tmp_path / "sw", n=1)
    out = tmp_path / "figs"
    assert main([str(sw), "--out", str(out), *args]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and says in err[0], err
    assert not out.exists()


def test_plot_of_nothing_is_a_clear_error(tmp_path, capsys):
    assert main([str(tmp_path / "nope")]) == 2
    assert "no such directory" in capsys.readouterr().err
    assert main([str(tmp_path)]) == 2
    assert "no complete runs" in capsys.readouterr().err


def test_report_takes_the_same_figure_options(tmp_path, capsys):
    from stbphd_cli.commands.report import main as report

    sw = two_worlds(tmp_path / "sw", n=2)
    assert report([str(sw), "--out", str(tmp_path / "r"), "--format", "tiff"]) == 2
    assert "--format tiff: allowed" in capsys.readouterr().err
    assert not (tmp_path / "r").exists()
    assert report([str(sw), "--out", str(tmp_path / "r"), "--format", "svg", "--dpi", "60"]) == 0
    figs = sorted(p.name for p in (tmp_path / "r").glob("fig_*"))
    assert figs == ["fig_sweep_sw_vs_loss.svg"]
