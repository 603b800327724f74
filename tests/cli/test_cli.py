"""The command line: exit codes, one-line errors, the bench output and JSON schema."""

import json
import subprocess
import sys

import pytest

from torchiso.cli import main


def test_bench_writes_records(tmp_path, capsys):
    out = tmp_path / "bench.json"
    rc = main(["bench", "--runs", "3", "--iters", "20", "--dim", "5", "--functions", "f1,f3",
               "--algorithms", "iso,gwo", "--quiet", "--out", str(out)])
    assert rc == 0
    text = capsys.readouterr().out
    assert "Worst" in text and "Rank" in text and "ISO" in text
    records = json.loads(out.read_text())
    assert len(records) == 4
    keys = {"function", "algorithm", "shifted", "worst", "best", "mean", "std", "rank", "seconds",
            "curve"}
    for r in records:
        assert keys <= set(r)
        assert len(r["curve"]) == 20 and len(r["finals"]) == 3
        assert r["best"] <= r["mean"] <= r["worst"]
        assert r["curve"][-1] == pytest.approx(r["mean"], rel=1e-6)
        assert r["shifted"] is False
    for fn in ("f1", "f3"):
        ranks = sorted(r["rank"] for r in records if r["function"] == fn)
        assert ranks in ([1, 2], [1, 1])


def test_bench_shifted_flag(tmp_path):
    out = tmp_path / "s.json"
    assert main(["bench", "--runs", "2", "--iters", "5", "--dim", "3", "--functions", "f1",
                 "--algorithms", "pso", "--shifted", "--quiet", "--out", str(out)]) == 0
    assert json.loads(out.read_text())[0]["shifted"] is True


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["bench", "--runs", "0"], "--runs"),
        (["bench", "--algorithms", "iso,nope"], "nope"),
        (["bench", "--functions", "f9"], "f9"),
        (["bench", "--dtype", "float16"], "--dtype"),
        (["bench", "--out", "/nonexistent-dir/x.json"], "/nonexistent-dir"),
        (["bench", "--rrd", "/nonexistent-dir/x.rrd"], "/nonexistent-dir"),
        (["frobnicate"], "frobnicate"),
    ],
)
def test_bad_arguments_exit_2_with_one_line(argv, needle, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert needle in err
    assert len(err.splitlines()) == 1
    assert "Traceback" not in err


def test_python_dash_m_entry_point():
    proc = subprocess.run([sys.executable, "-m", "torchiso", "bench", "--runs", "0"],
                          capture_output=True, text=True)
    assert proc.returncode == 2
    assert proc.stderr.count("\n") == 1 and "--runs" in proc.stderr


def test_result_file_has_ordinary_permissions(tmp_path):
    import os
    import stat

    from torchiso.core.io import write_json_atomic

    out = tmp_path / "r.json"
    write_json_atomic(out, {"a": 1})
    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE(out.stat().st_mode) == 0o666 & ~umask
    assert json.loads(out.read_text()) == {"a": 1}
    assert [p.name for p in tmp_path.iterdir()] == ["r.json"]  # no temporary left behind


def test_bbob_command(tmp_path, capsys):
    pytest.importorskip("cocoex")
    rec = tmp_path / "r.json"
    rc = main(["bbob", "--algorithms", "pso,cmaes", "--dims", "2", "--instances", "1-2",
               "--functions", "1,2", "--budget-multiplier", "50", "--out", str(tmp_path / "coco"),
               "--records", str(rec), "--quiet"])
    assert rc == 0
    text = capsys.readouterr().out
    assert "pso" in text and "cmaes" in text
    runs = json.loads(rec.read_text())["runs"]
    assert len(runs) == 2 * 2 * 2 and all(r["evaluations"] <= 100 for r in runs)
    assert (tmp_path / "coco" / "pso" / "i01" / "bbobexp_f1.info").exists()


@pytest.mark.parametrize(("argv", "needle"), [
    (["--dims", "7"], "dims: 7"),
    (["--instances", "a-b"], "--instances"),
    (["--functions", "30"], "functions: 30"),
    (["--budget-multiplier", "-1"], "--budget-multiplier"),
    (["--algorithms", "nope"], "nope"),
])
def test_bbob_bad_arguments(tmp_path, argv, needle, capsys):
    assert main(["bbob", "--out", str(tmp_path / "o"), *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert needle in err and len(err.splitlines()) == 1
    assert not (tmp_path / "o").exists()


def test_a_closed_pipe_ends_the_command_quietly():
    import subprocess
    import sys

    cmd = f"{sys.executable} -m torchiso plan --case 1 --iters 3 --pop 6 --quiet | head -c 10"
    out = subprocess.run(["bash", "-c", f"set -o pipefail; {cmd}"], capture_output=True, text=True,
                         timeout=120)
    assert out.stdout.startswith("paper case") and "Traceback" not in out.stderr


@pytest.mark.parametrize("argv", [
    ["bench", "--runs", "2", "--iters", "3", "--dim", "2", "--functions", "f1", "--algorithms", "gwo",
     "--quiet"],
    ["bbob", "--dims", "2", "--instances", "1", "--functions", "1", "--budget-multiplier", "5"],
])
def test_unsharded_commands_refuse_several_ranks(argv, monkeypatch, tmp_path, capsys):
    # torchrun's environment: every rank would run the whole study and write the same files
    monkeypatch.setenv("WORLD_SIZE", "2")
    out = tmp_path / "out"
    assert main([*argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err == (f"error: torchiso {argv[0]}: not sharded across processes (WORLD_SIZE=2); run it "
                   "as one process, without torchrun")
    assert not out.exists()


def test_one_rank_is_one_process(monkeypatch, tmp_path):
    monkeypatch.setenv("WORLD_SIZE", "1")  # torchrun --nproc_per_node 1: nothing to refuse
    out = tmp_path / "b.json"
    assert main(["bench", "--runs", "2", "--iters", "3", "--dim", "2", "--functions", "f1",
                 "--algorithms", "gwo", "--quiet", "--out", str(out)]) == 0
    assert len(json.loads(out.read_text())) == 1


def test_help_states_the_defaults(capsys):
    for argv in (["plan", "--help"], ["bbob", "--help"]):
        with pytest.raises(SystemExit) as done:
            main(argv)
        assert done.value.code == 0
    text = " ".join(capsys.readouterr().out.split())
    assert "--iters ITERS generations (default 100)" in text
    assert ("--polish K K gradient steps on the final plan (smooth cost; never worse, and a plan that "
            "passes the dense feasibility check still passes it) (default 0)") in text
    assert "--seed SEED random seed, 0 to 2^63 - 1 (default 0) " in text  # stated once, not twice
    assert "(default 1-24)" in text and "(default 2,5,10)" in text and "(default 1e4)" in text
    assert "--quiet no progress bar --compile" in text  # a flag has no default to state
