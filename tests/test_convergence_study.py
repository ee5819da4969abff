"""benchmarks/convergence.py's judgement of a sweep: the observed order, the 5 % test
and a sweep whose finest case ran only some of the runs."""

import json
import math

import pytest

from benchmarks.convergence import observed_order, summarise


def case(numbers, verdicts=None):
    return {"numbers": numbers, "verdicts": verdicts or {}}


def test_observed_order_of_a_first_and_a_second_order_sequence():
    h = [0.4, 0.2, 0.1]
    assert observed_order([1 + x for x in h]) == pytest.approx(1.0)
    assert observed_order([1 + x**2 for x in h]) == pytest.approx(2.0)
    # Changes of both signs have no order.
    assert observed_order([1.0, 1.1, 1.05]) is None


def test_a_number_is_judged_against_the_finest_case_that_has_it():
    """The last case ran the hinge only (--runs): the ball and socket's number is
    judged against the case before, and the hinge's against the last."""
    sweep = [
        case({"hinge_x_um": 10.0, "ball_y_per_mm": -1.40}, {"hinge holds": True}),
        case({"hinge_x_um": 12.0, "ball_y_per_mm": -1.30}, {"hinge holds": False}),
        case({"hinge_x_um": 13.0}, {"hinge holds": False}),
    ]
    s = summarise(sweep)
    hinge, ball = s["numbers"]["hinge_x_um"], s["numbers"]["ball_y_per_mm"]
    # 10 and 12 are 3 and 1 um from 13: past both 5 % (0.65 um) and the 0.5 um floor.
    assert hinge["within_5pc"] == [False, False, True]
    assert hinge["change_finest"] == pytest.approx(1.0)
    assert hinge["order"] == pytest.approx(math.log2(2.0 / 1.0))
    assert ball["values"] == [-1.40, -1.30, None]
    assert ball["within_5pc"] == [False, True, False]
    assert ball["change_finest"] == pytest.approx(0.10)
    # The two finest cases agree: a verdict, not unresolved.
    assert s["verdicts"]["hinge holds"]["verdict"] == "does not hold"


def test_a_verdict_that_flips_between_the_two_finest_is_unresolved():
    sweep = [case({}, {"v": False}), case({}, {"v": False}), case({}, {"v": True})]
    assert summarise(sweep)["verdicts"]["v"]["verdict"] == "unresolved"


def test_a_verdict_that_one_case_only_has_is_unresolved():
    """The ball and socket run at the coarsest level only: its verdict has nothing to
    be compared with and is unresolved, while the hinge's, at all three, stands; the
    two finest cases that have a verdict judge it, wherever they are in the sweep,
    and a verdict the finest case lacks says so."""
    sweep = [
        case({}, {"ball": True, "hinge": True, "paralysis": True}),
        case({}, {"hinge": True, "paralysis": True}),
        case({}, {"hinge": True}),
    ]
    verdicts = summarise(sweep)["verdicts"]
    assert verdicts["ball"]["verdict"] == "unresolved"
    assert verdicts["hinge"]["verdict"] == "holds"
    assert verdicts["paralysis"]["verdict"] == "holds, the finest level not run"


def test_the_cases_are_listed_and_a_case_not_among_them_is_refused(capsys):
    """A cluster job names its case (docs/cluster.md): the names --list prints are
    the mesh levels then the sub-step counts, and an unknown one stops the study
    before anything runs."""
    from mpi4py import MPI

    from benchmarks.convergence import main

    main(["--dim", "3", "--levels", "2", "--substeps", "1", "2", "--list"])
    names = capsys.readouterr().out.split() if MPI.COMM_WORLD.rank == 0 else None
    if names is not None:
        assert names == ["h0.125-n4-sub1", "h0.0625-n8-sub1", "h0.0625-n8-sub2"]
    with pytest.raises(SystemExit, match="--cases: h1-n1-sub1 not among"):
        main(["--dim", "3", "--levels", "2", "--cases", "h1-n1-sub1"])


def test_a_study_whose_runs_folder_is_gone_reads_its_committed_records(shared_tmp_path):
    """A study longer than a session resumes from the metrics it committed, and a
    cluster job of one case (--cases) writes the tables of every finished case.

    Run the coarsest 2D hinge (and biological-only growth) for one step as the job
    of that case: the second level is not run. Delete the runs, and the same job
    gives the same numbers from its records without running again. A job of the
    second level then reads the first back (it does not run it) and its tables are
    of both levels, not of its own case only. Before any of it, --report-only
    runs nothing and, with nothing finished, writes no table."""
    import shutil

    from mpi4py import MPI

    from benchmarks.convergence import main

    out, results = shared_tmp_path / "out", shared_tmp_path / "results"
    study = ["--dim", "2", "--levels", "2", "--sweep", "mesh", "--runs", "hinge-2d-share80"]
    study += ["--out", str(out), "--results", str(results), "--steps", "1"]
    comm = MPI.COMM_WORLD
    table = results / "convergence-2d-mesh-steps1.json"

    def cases_in_table():
        comm.barrier()  # rank 0 writes the records and tables after the others are done
        return [c["case"] for c in json.loads(table.read_text())["mesh_levels"]]

    # --report-only redraws the tables and runs nothing, whatever has not finished.
    main([*study, "--report-only"])
    comm.barrier()
    assert not table.exists() and not out.exists()
    main([*study, "--cases", "h0.125-n4-sub4"])
    assert cases_in_table() == ["h0.125-n4-sub4"]
    assert not (out / "h0.0625-n8-sub4").exists()
    first = table.read_text()
    case = results / "convergence-2d-runs" / "h0.125-n4-sub4"
    assert sorted(p.name for p in case.iterdir()) == [
        "biological-2d.csv",
        "biological-2d.toml",
        "biological-2d.versions.json",
        "hinge-2d-share80.csv",
        "hinge-2d-share80.toml",
        "hinge-2d-share80.versions.json",
    ]
    comm.barrier()
    if comm.rank == 0:
        shutil.rmtree(out)
    comm.barrier()
    main([*study, "--cases", "h0.125-n4-sub4"])
    comm.barrier()
    assert not out.exists()
    assert table.read_text() == first
    # The hinge's record ends after its first step's last sub-step.
    hinge = (case / "hinge-2d-share80.csv").read_text().splitlines()
    assert [line.split(",")[2] for line in hinge[1:]][-1] == "1"
    main([*study, "--cases", "h0.0625-n8-sub4"])
    assert cases_in_table() == ["h0.125-n4-sub4", "h0.0625-n8-sub4"]
    assert not (out / "h0.125-n4-sub4").exists()
    # With both finished, --report-only writes the same tables from the records alone.
    both = table.read_text()
    comm.barrier()
    if comm.rank == 0:
        shutil.rmtree(out)
    comm.barrier()
    main([*study, "--report-only"])
    comm.barrier()
    assert not out.exists()
    assert table.read_text() == both
