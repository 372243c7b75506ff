"""``--ray``: runs tracked on Ray actors give a local run's boxes and scores to the digit (eval,
sweep, a robustness protocol), a stopped run resumes without redoing a finished task, and bad
input (no ray, no cluster at ADDRESS) is one line and exit status 2.

One local Ray with two CPUs and two actors for the module; the sequences share one frame size
(96x128, 24 frames) so the actors compile each program once.
"""
import json
import sys

import numpy as np
import pytest

from jvtrack import cli, distributed, evaluation, robustness, sequences, sweeps, synthetic


def _ray_missing() -> bool:
    try:
        import ray  # noqa: F401
    except ImportError:
        return True
    return False


needs_ray = pytest.mark.skipif(_ray_missing(), reason='ray is not installed: pip install '
                                                      '"jvtrack[ray]" (the test extra has it)')


@pytest.fixture(scope="module")
def seqs():
    """Two 24-frame 96x128 synthetic sequences (as Sequence objects with their frames)."""
    out = []
    for name, seed in (("a", 0), ("b", 2)):
        s = synthetic.make_sequence(num_frames=24, height=96, width=128, seed=seed)
        out.append(sequences.Sequence(name, (), None, np.asarray(s.boxes, np.float64),
                                      frames=s.frames))
    return out


@pytest.fixture(scope="module")
def otb_root(tmp_path_factory, seqs, write_otb):
    """The sequences as OTB folders (PNG frames: decoded exactly as written)."""
    root = tmp_path_factory.mktemp("otb")
    for s in seqs:
        write_otb(root, s.name, s.frames, s.boxes, ext="png")
    return root


def _cli(capsys, *argv):
    status = cli.main(argv=[str(a) for a in argv])
    out, err = capsys.readouterr()
    return status, out, err


# the bad-input tests run before the module's Ray is started (an ADDRESS needs a process that is
# not connected yet)
def test_ray_not_installed_is_one_line_naming_the_extra(monkeypatch, capsys, otb_root,
                                                        tmp_path):
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray raises ImportError
    status, _, err = _cli(capsys, "eval", otb_root, "--ray", "--out", tmp_path / "e")
    assert status == 2
    assert err.strip().count("\n") == 0
    assert 'pip install "jvtrack[ray]"' in err


def test_ray_workers_without_ray(capsys, otb_root, tmp_path):
    status, _, err = _cli(capsys, "sweep", otb_root, "--param", "count_prior=0.01",
                          "--ray-workers", "2", "--out", tmp_path / "s")
    assert status == 2 and "--ray-workers" in err and "add --ray" in err


@needs_ray
def test_unreachable_address_is_one_line(capsys, otb_root, tmp_path):
    status, _, err = _cli(capsys, "eval", otb_root, "--ray", "127.0.0.1:1",
                          "--out", tmp_path / "e")
    assert status == 2
    assert err.strip().count("\n") == 0
    assert "--ray 127.0.0.1:1" in err and "no Ray cluster answers" in err
    assert not (tmp_path / "e" / "ray-tasks").exists()


def test_tasks_hold_enough_frames_and_every_run_once():
    runs = [distributed.Run(f"r{i}", i % 3, 0, i % 5, (0.0, 0.0, 1.0, 1.0)) for i in range(40)]
    lengths = [30, 50, 70]
    tasks = distributed.tasks_of(runs, lengths, min_frames=100)
    assert sorted(r.key for t in tasks for r in t) == sorted(r.key for r in runs)
    for t in tasks[:-1]:
        assert sum(lengths[r.sequence] - r.start for r in t) >= 100
    assert len(tasks) > 1
    with pytest.raises(ValueError, match="its own key"):
        distributed.tasks_of(runs + runs[:1], lengths)


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    """A local Ray with two CPUs and two actors; shut down at the module's end."""
    pytest.importorskip("ray", reason='ray is not installed: pip install "jvtrack[ray]"')
    mp = pytest.MonkeyPatch()
    mp.setenv("JVTRACK_CACHE_DIR", str(tmp_path_factory.mktemp("jax-cache")))
    try:
        with distributed.connect(workers=2) as c:
            assert c.workers == 2
            yield c
    finally:
        mp.undo()


@pytest.fixture
def counted(cluster, monkeypatch):
    """The module's cluster for the command line (its ``--ray`` connects to it and does not shut
    it down); the Outcome of each of its runs is appended to the list returned."""
    outcomes = []
    run = cluster.run

    def counting(*args, **kwargs):
        outcomes.append(run(*args, **kwargs))
        return outcomes[-1]

    monkeypatch.setattr(cluster, "run", counting)
    monkeypatch.setattr(cluster, "close", lambda: None)
    monkeypatch.setattr(distributed, "connect", lambda address, workers=None: cluster)
    return outcomes


def _scores(folder):
    """metrics.json without the timings (FPS and seconds are measured, not computed)."""

    def untimed(x):
        if isinstance(x, dict):
            return {k: untimed(v) for k, v in x.items() if k not in ("fps", "seconds")}
        return x

    return untimed(json.loads((folder / "metrics.json").read_text()))


@needs_ray
def test_eval_on_ray_gives_the_local_scores_and_reruns_nothing(capsys, counted, otb_root,
                                                               tmp_path):
    local, on_ray = tmp_path / "local", tmp_path / "ray"
    assert _cli(capsys, "eval", otb_root, "--out", local)[0] == 0
    assert _cli(capsys, "eval", otb_root, "--ray", "--out", on_ray)[0] == 0
    assert counted[-1].ran == counted[-1].tasks >= 1
    for name in ("a_color.txt", "b_color.txt"):
        assert (local / name).read_text() == (on_ray / name).read_text()
    scores = _scores(local)
    assert scores["color"]["sequences"]["a"]["auc"] > 0.1  # tracked, not an empty report
    assert _scores(on_ray) == scores
    # a rerun of the finished run tracks nothing and writes the same
    assert _cli(capsys, "eval", otb_root, "--ray", "--out", on_ray)[0] == 0
    assert counted[-1].ran == 0
    assert _scores(on_ray) == scores


@needs_ray
def test_sweep_command_on_ray_writes_the_local_table(capsys, counted, otb_root, tmp_path):
    local, on_ray = tmp_path / "local", tmp_path / "ray"
    grid = ("--param", "count_prior=0.005,0.05")
    assert _cli(capsys, "sweep", otb_root, *grid, "--out", local)[0] == 0
    assert _cli(capsys, "sweep", otb_root, *grid, "--ray", "--out", on_ray)[0] == 0
    assert counted[-1].ran == counted[-1].tasks >= 1
    assert len(list((on_ray / "ray-tasks").glob("*.npz"))) == counted[-1].tasks
    table = json.loads((local / "sweep.json").read_text())
    assert len(table["auc"]) == 2 and table["mean_auc"][0] > 0.1
    assert json.loads((on_ray / "sweep.json").read_text()) == table


@needs_ray
def test_sweep_on_ray_gives_the_local_boxes(cluster, seqs, tmp_path):
    tuples = [(s.name, s.frames, s.boxes) for s in seqs]
    grid = {"count_prior": [0.005, 0.05]}
    local = sweeps.sweep(tuples, grid, method="color")
    on_ray = sweeps.sweep(tuples, grid, method="color", cluster=cluster, folder=tmp_path)
    assert np.array_equal(local.auc, on_ray.auc)
    assert np.array_equal(local.precision20, on_ray.precision20)
    for p in range(2):
        for b in range(2):
            assert np.array_equal(local.boxes[p][b], on_ray.boxes[p][b])
    assert sweeps.markdown_table(local) == sweeps.markdown_table(on_ray)


@needs_ray
def test_robustness_on_ray_gives_the_local_scores_and_resumes(cluster, seqs, tmp_path):
    seq = seqs[0]
    _, local_runs, local = robustness.evaluate("SRE", seq.frames, seq.boxes, method="color")
    runs = robustness.protocol_runs("SRE", seq.boxes, image_hw=seq.frames.shape[1:3])
    items = robustness.cluster_runs(runs, key="a/color/SRE", sequence=0, setting=0)
    settings = [dict(method="color")]

    def scored(outcome):
        track = lambda frames, runs: [outcome.tracked[f"a/color/SRE/{r}"].boxes
                                      for r in range(len(runs.starts))]
        return robustness.evaluate("SRE", seq.frames, seq.boxes, track=track)

    whole = cluster.run([seq], settings, items, folder=tmp_path, min_frames=60)
    assert whole.ran == whole.tasks == 4  # 12 runs of 24 frames, 3 a task
    _, per_run, pooled = scored(whole)
    assert float(pooled.auc) == float(local.auc)
    for field in evaluation.SequenceMetrics._fields:
        assert np.array_equal(getattr(per_run, field), getattr(local_runs, field)), field
        assert np.array_equal(getattr(pooled, field), getattr(local, field)), field

    # stopped halfway: two tasks' files are there, two are not
    files = sorted(tmp_path.glob("*.npz"))
    assert len(files) == 4
    for f in files[:2]:
        f.unlink()
    resumed = cluster.run([seq], settings, items, folder=tmp_path, min_frames=60)
    assert (resumed.ran, resumed.tasks) == (2, 4)
    for key, tracked in whole.tracked.items():
        assert np.array_equal(resumed.tracked[key].boxes, tracked.boxes)
    again = cluster.run([seq], settings, items, folder=tmp_path, min_frames=60)
    assert again.ran == 0
    assert float(scored(again)[2].auc) == float(local.auc)


@needs_ray
def test_an_error_in_an_actor_is_raised_as_itself(cluster, seqs):
    bad = [distributed.Run("a/bad", 0, 0, 0, (-500.0, -500.0, 4.0, 4.0))]
    with pytest.raises(ValueError):
        cluster.run(seqs[:1], [dict(method="color")], bad)
