import argparse
import csv
import json
import subprocess
import sys

import pytest

from halo_vrp.cli import main


def _error_line(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert "Traceback" not in err[0]
    return err[0]


@pytest.mark.parametrize(
    "args, message",
    [
        (["solve", "nope.vrp", "--robots", "2"], "no such file"),
        (["solve", "{data}/nan_coord.tsp", "--robots", "2"], "non-finite"),
        (["solve", "{data}/bad_depot.vrp"], "unknown depot id"),
        (["solve", "{data}/malformed.tsp", "--robots", "2"], "non-numeric"),
        (["solve", "{data}/square.tsp"], "VEHICLES"),
    ],
)
def test_bad_input_gives_one_error_line(tmp_path, data_dir, capsys, args, message):
    args = [a.replace("{data}", str(data_dir)) for a in args] + ["--output-dir", str(tmp_path)]
    assert main(args) == 2
    line = _error_line(capsys)
    assert line.startswith("halo: error:") and message in line


def _exit_code(argv: list[str]) -> int:
    """``main``'s exit status, or argparse's for a malformed argument."""
    try:
        return main(argv)
    except SystemExit as exc:
        return exc.code


def test_zero_robots_is_rejected(tmp_path, data_dir, capsys):
    with pytest.raises(SystemExit) as exc:
        main(
            ["solve", str(data_dir / "square.tsp"), "--robots", "0", "--output-dir", str(tmp_path)]
        )
    assert exc.value.code != 0
    assert "must be at least 1" in capsys.readouterr().err


def test_generate_then_solve(tmp_path, capsys):
    inst = tmp_path / "g.vrp"
    assert main(["generate", "--tasks", "20", "--robots", "3", "--output", str(inst)]) == 0
    out = tmp_path / "out"
    assert main(["solve", str(inst), "--method", "sweep", "--output-dir", str(out), "--sol"]) == 0
    data = json.loads((out / "g.sweep.json").read_text())
    assert data["num_robots"] == 3
    assert sorted(t for r in data["routes"] for t in r) == list(range(2, 22))
    assert data["makespan"] >= data["lower_bound"]
    assert (out / "g.sweep.sol").exists()
    assert "makespan" in capsys.readouterr().out


def test_generate_npz_batch(tmp_path):
    path = tmp_path / "b.npz"
    assert (
        main(["generate", "--tasks", "8", "--robots", "2", "--count", "3", "--output", str(path)])
        == 0
    )
    out = tmp_path / "out"
    assert (
        main(["solve", str(path), "--robots", "2", "--method", "sweep", "--output-dir", str(out)])
        == 0
    )
    assert sorted(p.name for p in out.iterdir()) == [
        "b_0.sweep.json",
        "b_1.sweep.json",
        "b_2.sweep.json",
    ]


def test_entry_point_runs_without_traceback(tmp_path):
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "halo_vrp",
            "solve",
            "missing.tsp",
            "--output-dir",
            str(tmp_path),
        ],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 2
    assert proc.stderr.strip() == "halo: error: missing.tsp: no such file"


def test_simulate_writes_result_and_trace(tmp_path):
    out, trace = tmp_path / "r.json", tmp_path / "t.json"
    args = ["simulate", "--robots", "3", "--tasks", "12", "--hidden", "0.25", "--seed", "2"]
    assert main([*args, "--json", str(out), "--trace", str(trace)]) == 0
    data = json.loads(out.read_text())
    assert data["tasks_completed"] == data["tasks_total"] == 12
    assert data["makespan"] >= data["completion_time"]
    assert trace.stat().st_size > 0


def test_bad_checkpoint_gives_one_error_line(tmp_path, capsys):
    bad = tmp_path / "bad.pt"
    bad.write_text("junk")
    args = ["solve", "--method", "halo", "--model", str(bad), "--output-dir", str(tmp_path)]
    assert main(args) == 2
    assert "not a torch checkpoint" in _error_line(capsys)


def test_default_solve_uses_shipped_model(tmp_path):
    assert main(["solve", "--time-limit", "0.1", "--output-dir", str(tmp_path), "--plot"]) == 0
    data = json.loads((tmp_path / "default_n100_m5.halo-turns4+polish.json").read_text())
    assert data["method"] == "halo-turns4+polish"  # anytime: the halo start, polished
    assert sorted(t for r in data["routes"] for t in r) == list(range(2, 102))
    assert (tmp_path / "default_n100_m5.halo-turns4+polish.png").exists()


def test_solve_turns_and_samples(tmp_path, capsys):
    for args, method in (
        (["--turns", "1"], "halo-greedy"),
        (["--samples", "3"], "halo-turns4-samples3"),
    ):
        assert main(["solve", "--method", "halo", *args, "--output-dir", str(tmp_path)]) == 0
        data = json.loads((tmp_path / f"default_n100_m5.{method}.json").read_text())
        assert data["method"] == method
        assert sorted(t for r in data["routes"] for t in r) == list(range(2, 102))
    capsys.readouterr()
    for bad in (["--turns", "0"], ["--samples", "-1"], ["--time-limit", "0"], ["--seed", "x"]):
        code = _exit_code(["solve", *bad, "--output-dir", str(tmp_path)])
        err = capsys.readouterr().err.strip().splitlines()
        assert code == 2 and ("must be at least" in err[-1] or "must be above 0" in err[-1]
                              or "not int: 'x'" in err[-1]), err  # fmt: skip


def test_solve_without_load_rounds_visits_every_task_once(tmp_path, capsys):
    args = ["solve", "--method", "halo", "--load-rounds", "0", "--output-dir", str(tmp_path)]
    assert main(args) == 0
    data = json.loads((tmp_path / "default_n100_m5.halo-turns4.json").read_text())
    assert data["method"] == "halo-turns4"
    assert sorted(t for r in data["routes"] for t in r) == list(range(2, 102))
    capsys.readouterr()
    assert main(["solve", "--load-rounds", "-1", "--output-dir", str(tmp_path)]) == 2
    assert _error_line(capsys) == "halo: error: load rounds must be at least 0, got -1"


@pytest.mark.slow  # a simulated mission and a GIF
@pytest.mark.parametrize("policy", ["halo", "oracle"])
def test_simulate_policies_and_gif(tmp_path, policy):
    out, gif = tmp_path / "r.json", tmp_path / "run.gif"
    args = ["simulate", "--robots", "3", "--tasks", "10", "--policy", policy, "--seed", "1"]
    assert main([*args, "--json", str(out), "--gif", str(gif)]) == 0
    data = json.loads(out.read_text())
    assert data["tasks_completed"] == 10 and data["makespan"] >= data["completion_time"]
    assert gif.read_bytes()[:6] in (b"GIF87a", b"GIF89a")


@pytest.mark.slow  # a bench of missions
def test_bench_online_smoke(tmp_path):
    args = ["bench", "online", "--fleets", "2x6", "--seeds", "1", "--no-radio", "--no-faults"]
    args += ["--policies", "halo,own-route", "--jobs", "1", "--output-dir", str(tmp_path)]
    assert main(args) == 0
    rows = (tmp_path / "online.csv").read_text().splitlines()
    assert len(rows) == 1 + 2 * 3  # two policies, three hidden shares
    md = (tmp_path / "online.md").read_text()
    assert "| 2 | 6 | 0 |" in md
    # one seed: the no-beacon table holds each run's makespan_local, the time table the sum of
    # each policy's run times
    data = list(csv.DictReader(rows))
    local = md[md.index("without the beacon") :].splitlines()
    row = next(line for line in local if line.startswith("| 2 | 6 | 0 |"))
    cells = [float(c) for c in row.strip("|").split("|")[3:]]
    want = [
        float(next(r for r in data if r["policy"] == p and r["hidden"] == "0.0")["makespan_local"])
        for p in ("halo", "own-route")
    ]
    assert cells == pytest.approx(want, abs=1e-3)
    total = next(line for line in md.splitlines() if line.startswith("| all |"))
    spent = [float(c) for c in total.strip("|").split("|")[2:]]
    want = [
        sum(float(r["wall_s"]) for r in data if r["policy"] == p) for p in ("halo", "own-route")
    ]
    assert spent == pytest.approx(want, abs=1.0)
    # a policy that did not run at a fleet (like ortools-rh beyond 100 tasks) gets a blank
    # time cell there, not 0
    from halo_vrp.bench.online import markdown, read_partial

    typed = read_partial(tmp_path / "online.csv")
    bigger = [{**r, "robots": 3} for r in typed if r["policy"] == "halo"]
    times = markdown(typed + bigger, wall=1.0, jobs=1).split("Where the time goes")[1]
    row = next(line for line in times.splitlines() if line.startswith("| 3 | 6 |"))
    halo_s, own_s = (c.strip() for c in row.strip("|").split("|")[2:])
    assert own_s == "" and float(halo_s) == pytest.approx(want[0], abs=1.0)


@pytest.mark.slow  # a bench of missions
def test_bench_online_resumes_a_killed_run(tmp_path, capsys):
    args = ["bench", "online", "--fleets", "2x6", "--seeds", "2", "--no-radio", "--no-faults"]
    args += ["--policies", "greedy", "--jobs", "1", "--output-dir"]
    assert main([*args, str(tmp_path / "whole")]) == 0
    whole = (tmp_path / "whole" / "online.csv").read_text().splitlines()
    # a bench killed after two runs, halfway through writing the third
    killed = tmp_path / "killed"
    killed.mkdir()
    (killed / "online.partial.csv").write_text("\n".join([*whole[:3], whole[3][:20]]))
    capsys.readouterr()  # the first bench's progress bar
    assert main([*args, str(killed)]) == 2
    assert "--resume" in _error_line(capsys)
    assert main([*args, str(killed), "--resume"]) == 0
    again = (killed / "online.csv").read_text().splitlines()
    assert not (killed / "online.partial.csv").exists()
    assert again[:3] == whole[:3]  # kept as they were (their wall times too): not run again

    def measures(lines):  # all but the times
        rows = list(csv.DictReader(lines))
        return [{k: v for k, v in r.items() if "ms" not in k and k != "wall_s"} for r in rows]

    assert measures(again) == measures(whole) and len(again) == 1 + 2 * 3
    assert "2 of them resumed" in (killed / "online.md").read_text()


@pytest.mark.parametrize("args", [["--fleets", "10by100"], ["--policies", "nope"]])
def test_bench_online_bad_options(tmp_path, capsys, args):
    assert main(["bench", "online", *args, "--output-dir", str(tmp_path)]) == 2
    assert _error_line(capsys).startswith("halo: error:")


def test_bench_offline_writes_rows_and_provenance(tmp_path):
    args = ["bench", "offline", "--suite", "paper", "--instances", "1", "--methods", "sweep,halo"]
    assert main([*args, "--output-dir", str(tmp_path)]) == 0
    with (tmp_path / "paper.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert [(r["setting"], r["method"]) for r in rows] == [
        (f"n={n} m=10", m) for n in (50, 100, 600, 800, 1000) for m in ("sweep", "halo")
    ]
    assert all(float(r["makespan"]) >= float(r["lower_bound"]) - 1e-9 for r in rows)
    text = (tmp_path / "paper.md").read_text()
    assert "Command: `halo bench offline --suite paper" in text and "Commit: `" in text


MATRIX = """NAME: m
TYPE: MTSP
DIMENSION: 4
VEHICLES: 2
EDGE_WEIGHT_TYPE: EXPLICIT
EDGE_WEIGHT_FORMAT: FULL_MATRIX
EDGE_WEIGHT_SECTION
{rows}
EOF
"""
GOOD = [[0, 2, 4, 4], [2, 0, 3, 5], [4, 3, 0, 2], [4, 5, 2, 0]]


def _matrix_file(tmp_path, rows) -> str:
    path = tmp_path / "m.vrp"
    path.write_text(MATRIX.format(rows="\n".join(" ".join(map(str, r)) for r in rows)))
    return str(path)


@pytest.mark.parametrize(
    "rows, message",
    [
        (GOOD[:3], "holds 12 values; FULL_MATRIX of 4 nodes needs 16"),
        ([[0, 2, 4, 4], [2, 0, "nan", 5], [4, 3, 0, 2], [4, 5, 2, 0]], "non-finite entry"),
        ([[0, 2, 4, 4], [2, 0, -3, 5], [4, 3, 0, 2], [4, 5, 2, 0]], "negative entry"),
        ([[0, 2, 4, 4], [2, 1, 3, 5], [4, 3, 0, 2], [4, 5, 2, 0]], "non-zero diagonal"),
        ([[0, 2, 4, 4], [2, 0, 3, 5], [4, 9, 0, 2], [4, 5, 2, 0]], "needs symmetric costs"),
    ],
)
def test_bad_matrices_give_one_error_line_and_exit_2(tmp_path, capsys, rows, message):
    path = _matrix_file(tmp_path, rows)
    assert main(["solve", path, "--method", "sweep", "--output-dir", str(tmp_path)]) == 2
    line = _error_line(capsys)
    assert line.startswith(f"halo: error: {path}") or "symmetric" in message
    assert message in line


def test_asymmetric_matrix_defaults_to_ortools_and_checks(tmp_path, capsys):
    rows = [[0, 2, 4, 4], [2, 0, 3, 5], [4, 9, 0, 2], [4, 5, 2, 0]]
    path = _matrix_file(tmp_path, rows)
    out = tmp_path / "out"
    assert main(["solve", path, "--time-limit", "0.2", "--output-dir", str(out)]) == 0
    data = json.loads((out / "m.ortools.json").read_text())
    assert data["method"] == "ortools"
    assert main(["check", path, str(out / "m.ortools.json")]) == 0
    assert "valid" in capsys.readouterr().out


def test_speeds_change_the_answer_and_check_recomputes(tmp_path, capsys):
    path = _matrix_file(tmp_path, GOOD)
    out = tmp_path / "out"
    assert main(["solve", path, "--iterations", "20", "--output-dir", str(out),
                 "--speeds", "1,2"]) == 0  # fmt: skip
    data = json.loads((out / "m.halo-turns4+polish.json").read_text())
    assert data["makespan"] == pytest.approx(5.0)  # by hand: {2} at speed 1, {3, 4} at speed 2
    assert main(["check", path, str(out / "m.halo-turns4+polish.json"), "--speeds", "1,2"]) == 0
    capsys.readouterr()
    assert main(["check", path, str(out / "m.halo-turns4+polish.json")]) == 2  # unit speeds: longer
    assert "claimed" in _error_line(capsys)
    assert main(["solve", path, "--speeds", "1,2,3", "--output-dir", str(out)]) == 2
    assert "3 speeds for 2 robots" in _error_line(capsys)


def test_help_texts_show_no_markup():
    from halo_vrp.cli import build_parser

    parser = build_parser()
    texts = [parser.format_help()]
    stack = [parser]
    while stack:
        for action in stack.pop()._actions:
            if isinstance(action, argparse._SubParsersAction):
                for sub in action.choices.values():
                    texts.append(sub.format_help())
                    stack.append(sub)
    assert len(texts) > 10
    for text in texts:
        assert "``" not in text and ":class:" not in text and ":func:" not in text, text


def test_solutions_are_named_by_method_and_a_replaced_one_is_said(tmp_path, capsys):
    inst = tmp_path / "g.vrp"
    assert main(["generate", "--tasks", "12", "--robots", "2", "--output", str(inst)]) == 0
    out = tmp_path / "out"
    for method in ("sweep", "ortools", "sweep"):
        args = ["solve", str(inst), "--method", method, "--time-limit", "0.1"]
        assert main([*args, "--output-dir", str(out)]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["g.ortools.json", "g.sweep.json"]
    assert "replacing 1 of the same instance and method" in capsys.readouterr().out


def test_bad_inputs_that_used_to_escape_are_one_error_line(tmp_path, capsys):
    import matplotlib.pyplot as plt
    import numpy as np

    black = tmp_path / "black.png"
    plt.imsave(black, np.zeros((8, 8)), cmap="gray")
    a_file = tmp_path / "afile"
    a_file.write_text("")
    (tmp_path / "adir").mkdir()
    cube = tmp_path / "cube.tsp"
    cube.write_text(
        "NAME: c\nTYPE: TSP\nDIMENSION: 3\nEDGE_WEIGHT_TYPE: EUC_3D\nNODE_COORD_SECTION\n"
        "1 0 0 0\n2 1 0 0\n3 0 1 1\nEOF\n"
    )
    out = str(tmp_path / "out")
    for argv, message in (
        (["map", "grid", str(black), "--tasks", "3", "--robots", "1", "--output",
          str(tmp_path / "b.npz")], "no free cell"),
        (["solve", "--output-dir", str(a_file)], "afile: a file, not a folder"),
        (["solve", "--robots", "1000000000", "--output-dir", out],
         "a solve of 1000000000 robots and 100 tasks needs about"),
        (["generate", "--tasks", "5", "--robots", "2", "--output", str(tmp_path / "g.txt")],
         "a .vrp/.tsp file, an .npz, or a directory"),
        (["solve", str(tmp_path / "adir"), "--robots", "2", "--output-dir", out],
         "adir: a directory, not an instance file"),
        (["solve", str(cube), "--robots", "2", "--output-dir", out],
         "EUC_3D (3-D coordinates) is not supported"),
        (["solve", "--time-limit", "-1", "--output-dir", out], "time limit must be above 0"),
    ):  # fmt: skip
        capsys.readouterr()
        assert _exit_code(argv) == 2, argv
        line = _error_line(capsys)
        assert line.startswith("halo: error:") and message in line, (argv, line)
    assert not (tmp_path / "g.txt").exists()


def test_the_asymmetric_refusal_names_its_file(tmp_path, capsys):
    import numpy as np

    path = tmp_path / "oneway.npz"
    np.savez(path, dist=np.array([[0, 1, 9], [9, 0, 1], [1, 9, 0]], float), vehicles=1)
    argv = ["solve", str(path), "--method", "anytime", "--output-dir", str(tmp_path / "o")]
    assert main(argv) == 2
    assert f"{path}: method anytime needs symmetric costs" in _error_line(capsys)


def test_check_recomputes_every_route_length(tmp_path, capsys):
    path = _matrix_file(tmp_path, GOOD)
    out = tmp_path / "out"
    assert main(["solve", path, "--method", "sweep", "--output-dir", str(out)]) == 0
    solved = out / "m.sweep.json"
    data = json.loads(solved.read_text())
    longest = data["route_lengths"].index(max(data["route_lengths"]))
    data["route_lengths"][1 - longest] -= 0.5  # the shorter route: the makespan still holds
    solved.write_text(json.dumps(data))
    capsys.readouterr()
    assert main(["check", path, str(solved)]) == 2
    assert f"robot {1 - longest}'s route length" in _error_line(capsys)


def test_a_batch_goes_on_past_a_failed_file(tmp_path, capsys, monkeypatch):
    import numpy as np

    from halo_vrp.baselines import ortools_minmax

    files = []
    for seed in range(3):
        files.append(tmp_path / f"g{seed}.vrp")
        main(["generate", "--tasks", "12", "--robots", "2", "--seed", str(seed), "--output",
              str(files[-1])])  # fmt: skip
    nan = tmp_path / "nan.npz"
    np.savez(nan, locs=np.full((1, 5, 2), np.nan))
    real = ortools_minmax.ortools_routes
    # OR-Tools finds no solution for the first file in its time
    monkeypatch.setattr(ortools_minmax, "ortools_routes", lambda inst, *a, **k: None
                        if inst.name == "g0" else real(inst, *a, **k))  # fmt: skip
    out = tmp_path / "out"
    argv = ["solve", *map(str, [files[0], nan, *files[1:]]), "--robots", "2", "--method",
            "ortools", "--time-limit", "0.2", "--output-dir", str(out)]  # fmt: skip
    capsys.readouterr()
    assert main(argv) == 2
    err = [line for line in capsys.readouterr().err.splitlines() if line.startswith("halo")]
    assert len(err) == 2 and all(line.startswith("halo: error:") for line in err), err
    assert "g0.vrp: OR-Tools found no solution" in err[1] and "nan.npz" in err[0]
    assert sorted(p.name for p in out.iterdir()) == ["g1.ortools.json", "g2.ortools.json"]
