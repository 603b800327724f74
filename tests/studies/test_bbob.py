"""The BBOB runner: COCO sees every evaluation within the budget, its folders are what cocopp reads,
bad arguments fail in one line before any work."""

import warnings

import pytest

from torchiso.studies.bbob import check_settings, format_summary, parse_int_list, run_bbob

cocoex = pytest.importorskip("cocoex")


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    out = tmp_path_factory.mktemp("bbob")
    study = run_bbob(["gwo", "cmaes", "so"], dims=[2], instances=[1, 3], functions=[1, 21],
                     budget_multiplier=100, out=out)
    return out, study


def test_runs_use_the_budget_or_stop_at_the_target(tiny):
    _, study = tiny
    runs = study["runs"]
    assert len(runs) == 3 * 2 * 2
    for r in runs:
        assert r["evaluations"] <= 200
        assert r["final_target_hit"] or r["evaluations"] == 200
    # GWO cannot reach 1e-8 in 200 evaluations on 2-D sphere: it spends the whole budget
    assert all(r["evaluations"] == 200 for r in runs if r["algorithm"] == "gwo")
    so = [r for r in runs if r["algorithm"] == "so"]
    # 50 evaluations in the first generation, then 2N = 100 a generation: ceil(150 / 100) more
    assert all(r["iters"] == 3 for r in so)
    assert "gwo" in format_summary(study)


def test_output_is_what_cocopp_reads(tiny):
    pproc = pytest.importorskip("cocopp.pproc")
    out, study = tiny
    for alg in ("gwo", "cmaes", "so"):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            data = pproc.DataSetList(str(out / alg))
        assert sorted(ds.funcId for ds in data) == [1, 21]
        for ds in data:
            assert ds.dim == 2 and sorted(ds.instancenumbers) == [1, 3]
            mine = {r["instance"]: r for r in study["runs"]
                    if r["algorithm"] == alg and r["function"] == ds.funcId}
            for inst, evals in zip(ds.instancenumbers, ds.maxevals, strict=True):
                assert evals == mine[inst]["evaluations"]


def test_parse_int_list():
    assert parse_int_list("dims", "2,5,10") == [2, 5, 10]
    assert parse_int_list("instances", "1-3,7") == [1, 2, 3, 7]
    with pytest.raises(ValueError, match="instances"):
        parse_int_list("instances", "3-1")


@pytest.mark.parametrize(("kwargs", "needle"), [
    ({"dims": [7]}, "dims: 7"),
    ({"functions": [25]}, "functions: 25"),
    ({"instances": [0]}, "instances: 0"),
    ({"budget_multiplier": 0}, "budget_multiplier"),
    ({"algorithms": ["nope"]}, "nope"),
    ({"pop_size": 2}, "pop_size"),
])
def test_bad_settings_one_line(tmp_path, kwargs, needle):
    args = {"algorithms": ["iso"], "dims": [2], "instances": [1], "functions": [1],
            "budget_multiplier": 10.0, "pop_size": 50, "out": tmp_path / "o"} | kwargs
    with pytest.raises(ValueError, match=needle) as exc:
        check_settings(**args)
    assert "\n" not in str(exc.value)


def test_existing_algorithm_folder_is_refused(tmp_path):
    (tmp_path / "iso").mkdir()
    with pytest.raises(ValueError, match="exists"):
        check_settings(["iso"], [2], [1], [1], 10.0, 50, tmp_path)
