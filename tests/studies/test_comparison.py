import json

import pytest

from torchiso.cli import main
from torchiso.studies.comparison import format_comparison, run_comparison
from torchiso.uav import Scenario


def test_comparison_record():
    sc = Scenario.paper_case(1)
    study = run_comparison(sc, ["iso", "gwo", "pso"], runs=3, iters=4, pop_size=6)
    algs = study["algorithms"]
    assert set(algs) == {"iso", "gwo", "pso"}
    assert sorted(r["rank"] for r in algs.values())[0] == 1
    for a, r in algs.items():
        assert len(r["finals"]) == 3 and len(r["curve"]) == 4
        assert r["best"] <= r["mean"] <= r["worst"]
        assert 0.0 <= r["feasible_share"] <= 1.0
        if a != "iso":
            assert 0.0 <= r["vs_iso"]["p_value"] <= 1.0
    assert algs["pso"]["params"]["w_max"] == 0.96  # §3.3 inertia
    assert "ISO" in format_comparison(study)


def test_compare_cli(tmp_path, capsys):
    out = tmp_path / "c.json"
    rc = main(["compare", "--case", "1", "--algorithms", "iso,de", "--runs", "2", "--iters", "3",
               "--pop", "6", "--quiet", "--out", str(out)])
    assert rc == 0
    study = json.loads(out.read_text())
    assert study["case"] == 1 and set(study["algorithms"]) == {"iso", "de"}
    assert "p vs ISO" in capsys.readouterr().out


def test_compare_plot(tmp_path):
    pytest.importorskip("matplotlib")
    png = tmp_path / "c.png"
    assert main(["compare", "--case", "1", "--algorithms", "iso,gwo", "--runs", "2", "--iters",
                 "3", "--pop", "6", "--quiet", "--plot", str(png)]) == 0
    assert png.read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize(("argv", "needle"), [
    (["compare", "--algorithms", "iso,xyz"], "xyz"),
    (["compare", "--runs", "0"], "--runs"),
    (["compare", "--plot", "/nonexistent/p.png"], "/nonexistent"),
])
def test_compare_bad_input(argv, needle, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert needle in err and len(err.splitlines()) == 1


def test_compare_records_curves(tmp_path):
    from torchiso.monitors.rerun import read_rows

    rrd = tmp_path / "c.rrd"
    assert main(["compare", "--case", "1", "--algorithms", "iso,gwo", "--runs", "2", "--iters",
                 "4", "--pop", "6", "--quiet", "--rrd", str(rrd)]) == 0
    assert rrd.exists() and not (tmp_path / "c.rrd.partial").exists()
    for alg in ("iso", "gwo"):
        gens, values = read_rows(rrd, f"curves/paper case 1/{alg}", "Scalars:scalars")
        assert len(gens) == 4


def test_all_expands_to_every_registered_algorithm():
    from torchiso.algorithms.registry import ALGORITHMS
    from torchiso.studies.comparison import expand_algorithms

    assert expand_algorithms(["all"]) == list(ALGORITHMS)
    both = expand_algorithms(["gwo", "all"])
    assert both[0] == "gwo" and len(both) == len(ALGORITHMS)
    with pytest.raises(ValueError, match="nope"):
        expand_algorithms(["nope"])


def test_compare_cli_all(tmp_path):
    from torchiso.algorithms.registry import ALGORITHMS

    out = tmp_path / "c.json"
    assert main(["compare", "--case", "1", "--algorithms", "all", "--runs", "2", "--iters", "2",
                 "--pop", "6", "--quiet", "--out", str(out)]) == 0
    assert set(json.loads(out.read_text())["algorithms"]) == set(ALGORITHMS)


def test_polish_rows_are_reported_and_never_worse():
    from torchiso.uav import Scenario

    study = run_comparison(Scenario.paper_case(1), ["iso"], runs=3, iters=8, pop_size=10, seed=0,
                           polish=20)
    plain, polished = study["algorithms"]["iso"], study["algorithms"]["iso+polish"]
    assert all(b <= a for a, b in zip(plain["finals"], polished["finals"], strict=True))
    assert polished["polish"]["steps"] == 20 and polished["seconds"] >= plain["seconds"]
    assert "ISO+POLISH" in format_comparison(study)
