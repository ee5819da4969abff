"""benchmarks/interpretations.py keeps what it reads of every finished run with its
results: a study whose runs' folder is gone (a new session, a cleaned `out`) reads
them back and runs only what is new, its table keeps every combination made so far,
and a run that two combinations share is made once."""

import dataclasses
import json
import shutil

from mpi4py import MPI

import models
from benchmarks import interpretations
from runs import config as run_config


def first_step_on_the_coarsest_mesh(load):
    """The shipped run on the coarsest mesh and for its first growth step only: what
    is tested is what the study keeps and reads back, not the runs' physics."""

    def shortened(name):
        config = load(name)
        return dataclasses.replace(
            config,
            joint=config.joint.replace(mesh=models.MeshSize(size_mm=0.125, contact_facets=4)),
            phases=(dataclasses.replace(config.phases[0], steps=1),),
        )

    return shortened


def test_a_study_whose_runs_are_gone_reads_back_what_it_kept(shared_tmp_path, monkeypatch):
    """The paralysis under one combination; its runs' folder deleted; then under that
    combination, another pivot (the aligned paralysis is the same run: copied, not
    run) and another stimulus (run): the first is read back, not run, with the same
    numbers, and the table has them all, and a row of the table written before whose
    runs were not kept, carried on and marked as such."""
    monkeypatch.setattr(run_config, "load", first_step_on_the_coarsest_mesh(run_config.load))
    comm = MPI.COMM_WORLD
    out, results = shared_tmp_path / "out", shared_tmp_path / "results"
    study = ["--dim", "2", "--runs", "paralysis-2d-share80", "--direction", "distal_axis"]
    study += ["--out", str(out), "--results", str(results)]
    table = results / "interpretations-2d.json"

    def rows():
        comm.barrier()  # rank 0 writes the table after the others are done
        return {r["combination"]: r for r in json.loads(table.read_text())}

    interpretations.main([*study, "--pivot", "proximal_centre"])
    first = rows()
    signed = "proximal_centre-distal_axis-signed-band0"
    assert list(first) == [signed]
    assert {o["run"] for o in first[signed]["outcomes"]} == {
        "biological-2d",
        "paralysis-2d-share80",
    }
    kept = results / "interpretations-2d-runs" / signed / "paralysis-2d-share80"
    assert (kept / "profiles" / "step-0001.csv").is_file()
    # A row of a table written before the runs were kept: carried on, marked.
    made_before = "rolling-distal_axis-signed-band0"
    comm.barrier()
    if comm.rank == 0:
        shutil.rmtree(out)
        earlier = [first[signed], {**first[signed], "combination": made_before}]
        table.write_text(json.dumps(earlier))
    comm.barrier()

    interpretations.main(
        [*study, "--pivot", "proximal_centre", "distal_centre", "--stimulus", "signed"]
        + ["compressive"]
    )
    second = rows()
    twin = "distal_centre-distal_axis-signed-band0"
    compressive = "proximal_centre-distal_axis-compressive-band0"
    made = [signed, twin, compressive, twin.replace("signed", "compressive"), made_before]
    assert sorted(second) == sorted(made)
    assert second[signed] == {**first[signed], "not_kept": []}
    assert second[made_before]["not_kept"] == ["biological-2d", "paralysis-2d-share80"]
    assert second[made_before]["outcomes"] == first[signed]["outcomes"]
    assert "†" in (results / "interpretations-2d.md").read_text()
    # Read back, or copied from the combination that made it: neither run again.
    assert not (out / signed).exists() and not (out / twin).exists()
    assert second[twin]["outcomes"] == first[signed]["outcomes"]
    assert (out / compressive / "paralysis-2d-share80").is_dir()
