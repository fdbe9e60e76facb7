"""The command-line fuzzer (visuomotor.bench.fuzz) and the error paths it found."""

import json

import numpy as np

from visuomotor.bench import fuzz
from visuomotor.cli import build_parser, main


def test_inputs_are_drawn_from_the_parser_deterministically(tmp_path):
    commands = fuzz.leaf_commands(build_parser())
    names = {" ".join(p) for p, _ in commands}
    assert {"servo", "bench servo", "train vs", "disassemble", "calibrate handeye"} <= names
    assert not names & {"console", "bench console", "bench fuzz"}

    def draw(seed):
        rng = np.random.default_rng(seed)
        return [fuzz.draw_input(commands, rng, tmp_path, k, set()) for k in range(30)]

    a, b = draw(3), draw(3)
    assert [x for x in a if x[0] != "servo"] == [x for x in b if x[0] != "servo"]  # servo inputs name fresh files
    assert all(str(tmp_path) in v for argv in a for v in argv if "/" in v)  # every path in the sandbox
    for argv in a:  # a pool would make a stopped run wait: workers/jobs are 1 or invalid, the backend sequential
        for opt in ("--workers", "--jobs"):
            if opt in argv:
                assert argv[argv.index(opt) + 1] in ("1", "0", "-1", "x")
        assert "ray" not in argv and "processes" not in argv


def test_run_one_tells_a_traceback_from_a_clean_error(monkeypatch, tmp_path):
    assert fuzz.run_one(["servo", "--scenario", str(tmp_path / "missing.yaml")], 30)["outcome"] == "rejected"
    assert fuzz.run_one(["bench", "servo", "--workers", "0"], 30)["outcome"] == "usage"
    import visuomotor.cli.servo as servo_cli

    def boom(args):
        raise KeyError("a bug")

    monkeypatch.setattr(servo_cli, "_cmd_servo", boom)
    rec = fuzz.run_one(["servo", "--scenario", "x.yaml"], 30)
    assert rec["outcome"] == "traceback" and "KeyError" in rec["error"]


def test_a_run_over_its_budget_is_stopped_and_counted(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    rec = fuzz.run_one(["bench", "faults", "--workers", "1", "--out", str(tmp_path / "f")], 0.5)
    assert rec["outcome"] == "budget"


def test_the_error_paths_the_fuzzer_found_end_in_exit_2(tmp_path, capsys):
    a_file = tmp_path / "a_file.txt"
    a_file.write_text("not a model\n")
    # --out is a file: the option is named (was: FileExistsError)
    assert main(["bench", "faults", "--quick", "--workers", "1", "--out", str(a_file)]) == 2
    assert "--out" in capsys.readouterr().err
    # a JSON option that is not an object (was: exit 1 through SystemExit(str))
    try:
        main(["train", "vs", "--env", "-1", "--out", str(tmp_path / "t")])
    except SystemExit as exc:
        assert exc.code == 2
    assert "--env must be a JSON object" in capsys.readouterr().err
    # a model file that is not one (was: UnpicklingError)
    assert main(["perception", "evaluate", "--data", str(tmp_path), "--model", str(a_file),
                 "--out", str(tmp_path / "e")]) == 2
    assert "not a visuomotor detector model" in capsys.readouterr().err


def test_bench_fuzz_round_trip(tmp_path):
    assert main(["bench", "fuzz", "--inputs", "24", "--workers", "1", "--budget-s", "2", "--out", str(tmp_path)]) in (0, 1)
    res = json.loads((tmp_path / "results.json").read_text())
    assert sum(res["totals"].values()) == 24 and res["targets"][1]["passed"], res["failures"]
    assert not res["targets"][0]["passed"]  # 24 < 10,000: the count target reports its real number
    assert (tmp_path / "report.md").is_file()
    assert main(["bench", "fuzz", "--inputs", "0", "--out", str(tmp_path)]) == 2
