"""Which commit made a results folder and whether it is stale (`studies.provenance`), on a throwaway git
repository, and the re-run that vouches for a folder (`studies.reproduce`). Each test names the bug (mutant) it
is there to catch."""

import csv
import json
import shutil
import subprocess

import pytest

from studies import provenance


# --- staleness -----------------------------------------------------------------------------------------------


def _git(root, *args):
    out = subprocess.run(["git", "-C", str(root), "-c", "user.name=t", "-c", "user.email=t@example.org",
                          "-c", "commit.gpgsign=false", *args], capture_output=True, text=True, check=True)
    return out.stdout.strip()


def _commit_file(root, path, text):
    (root / path).parent.mkdir(parents=True, exist_ok=True)
    (root / path).write_text(text)
    _git(root, "add", path)
    _git(root, "commit", "-q", "-m", f"change {path}")
    return _git(root, "rev-parse", "--short", "HEAD")


@pytest.fixture
def repo(tmp_path, monkeypatch):
    if shutil.which("git") is None:
        pytest.skip("git is not installed")
    monkeypatch.setenv("GIT_CEILING_DIRECTORIES", str(tmp_path))
    root = tmp_path / "repo"
    root.mkdir()
    _git(root, "init", "-q")
    _commit_file(root, "armear_jax/a.py", "x = 1\n")
    return root


def test_staleness_follows_the_study_code_in_a_git_repo(repo):
    """Kills: no dependency filter (any later commit makes it stale), imports not followed (through a package
    ``__init__``, a relative import, an import inside a function, another study's run), "+dirty" not stripped,
    the commit range reversed (HEAD..commit), provenance.json not preferred."""
    _commit_file(repo, "studies/enhancement/run.py", "def run():\n    from .. import store\n")
    _commit_file(repo, "studies/min_wer/run.py", "from studies.enhancement import run as E\n")
    _commit_file(repo, "armear_jax/b.py", "y = 1\n")  # imported by nothing
    made = _commit_file(repo, "studies/ssl/run.py", "import armear_jax.a\n")
    folder = repo / "results"
    folder.mkdir()
    (folder / "realism.json").write_text(json.dumps({"preset": "lab", "commit": made}))
    assert provenance.results_commit(folder) == made
    assert provenance.staleness(folder, "ssl", root=repo) is None  # current
    (folder / "realism.json").write_text(json.dumps({"preset": "lab", "commit": made + "+dirty"}))
    assert provenance.staleness(folder, "ssl", root=repo) is None  # "+dirty" is that commit
    _commit_file(repo, "README.md", "docs\n")  # unrelated to any study
    _commit_file(repo, "armear_jax/b.py", "y = 2\n")  # library code no study imports
    _commit_file(repo, "studies/store.py", "store = 1\n")  # imported by the enhancement run only
    assert provenance.staleness(folder, "ssl", root=repo) is None
    stale = provenance.staleness(folder, "min_wer", root=repo)  # min_wer runs the enhancement run's code
    later = _git(repo, "rev-parse", "--short", "HEAD")
    assert stale is not None and later in stale and stale.endswith("changed studies/store.py")
    _commit_file(repo, "armear_jax/__init__.py", "from . import b\n")  # every armear_jax import runs this
    changed = _commit_file(repo, "armear_jax/b.py", "y = 3\n")
    reason = provenance.staleness(folder, "ssl", root=repo)
    date = _git(repo, "log", "-1", "--format=%cs")
    assert reason == f"made at {made}+dirty, before {changed} ({date}) changed armear_jax/__init__.py and armear_jax/b.py"
    (folder / "provenance.json").write_text(json.dumps({"commit": changed}))  # preferred over realism.json
    assert provenance.results_commit(folder) == changed
    assert provenance.staleness(folder, "ssl", root=repo) is None


def test_a_docstring_or_comment_edit_leaves_results_current_and_package_data_does_not(repo):
    """Kills: a docstring or comment edit counted as a change, a code change inside a function that keeps its
    docstring missed, package data (weights) the code names not counted because no import names it, data it
    never names counted."""
    made = _commit_file(repo, "studies/ssl/run.py", '"""Run."""\nimport armear_jax.a\n')
    folder = repo / "results"
    folder.mkdir()
    (folder / "provenance.json").write_text(json.dumps({"commit": made}))
    _commit_file(repo, "armear_jax/a.py", '"""Module.\n\n>>> 1 + 1\n2\n"""\n\nx = 1  # one\n\n\ndef f():\n'
                                        '    """Doc."""\n    return x\n')
    assert provenance.staleness(folder, "ssl", root=repo) is not None  # a new function is code
    (folder / "provenance.json").write_text(json.dumps({"commit": _git(repo, "rev-parse", "--short", "HEAD")}))
    _commit_file(repo, "armear_jax/a.py", '"""Module, reworded."""\nx = 1\n\n\ndef f():\n    return x  # same\n')
    _commit_file(repo, "studies/ssl/run.py", "import armear_jax.a  # no docstring now\n")
    assert provenance.staleness(folder, "ssl", root=repo) is None
    _commit_file(repo, "armear_jax/a.py", '"""Module, reworded."""\nx = 1\n\n\ndef f():\n    """Doc."""\n    return -x\n')
    assert provenance.staleness(folder, "ssl", root=repo).endswith("changed armear_jax/a.py")
    _commit_file(repo, "armear_jax/a.py", '"""Module."""\nWEIGHTS = "weights.json"\n\n\ndef f():\n    return -1\n')
    (folder / "provenance.json").write_text(json.dumps({"commit": _git(repo, "rev-parse", "--short", "HEAD")}))
    _commit_file(repo, "armear_jax/data/other.json", "[2]\n")  # data no code of the study names
    assert provenance.staleness(folder, "ssl", root=repo) is None
    _commit_file(repo, "armear_jax/data/weights.json", "[1]\n")
    assert provenance.staleness(folder, "ssl", root=repo).endswith("changed armear_jax/data/weights.json")


def test_imported_modules_resolves_relative_and_nested_imports():
    """Kills: relative imports resolved from the wrong package (a package ``__init__`` is its own package),
    ``from X import Y`` not offering X.Y, imports inside functions missed."""
    source = "import a.b\nfrom . import c\nfrom ..d import e, f\ndef g():\n    from h import i\n"
    assert provenance.imported_modules(source, "p/q/m.py") == {"a.b", "p.q", "p.q.c", "p.d", "p.d.e", "p.d.f",
                                                                "h", "h.i"}
    assert provenance.imported_modules("from . import c\n", "p/q/__init__.py") == {"p.q", "p.q.c"}
    assert provenance.imported_modules("def (:\n", "p/m.py") == set()


def test_a_reproduction_moves_the_staleness_base_forward_but_only_along_history(repo):
    """Kills: reproduced.json ignored, a reproduction at a commit that does not descend from the results' commit
    (another branch, an older one) accepted, one made after HEAD (an older checkout) accepted, the reason not
    naming the reproduction."""
    made = _commit_file(repo, "studies/ssl/run.py", "import armear_jax.a\n")
    folder = repo / "results"
    folder.mkdir()
    (folder / "provenance.json").write_text(json.dumps({"commit": made}))
    refactor = _commit_file(repo, "armear_jax/a.py", "x = 1.0\n")  # a refactor the reproduction vouches for
    assert provenance.staleness(folder, "ssl", root=repo) is not None
    (folder / "reproduced.json").write_text(json.dumps({"commit": refactor, "rows": 3, "identical": True}))
    assert provenance.staleness(folder, "ssl", root=repo) is None
    changed = _commit_file(repo, "armear_jax/a.py", "x = 3\n")
    reason = provenance.staleness(folder, "ssl", root=repo)
    assert reason.startswith(f"made at {made} (reproduced at {refactor}), before {changed}")
    _git(repo, "checkout", "-q", "--detach", made)  # a checkout older than the reproduction: the results' own
    assert provenance.staleness(folder, "ssl", root=repo) is None
    _git(repo, "checkout", "-q", "--detach", changed)
    older = _git(repo, "rev-list", "--max-parents=0", "HEAD")[:7]  # before the results were made
    (folder / "reproduced.json").write_text(json.dumps({"commit": older}))
    assert "reproduced" not in provenance.staleness(folder, "ssl", root=repo)


def test_reproduce_compares_every_field_but_the_wall_clock(tmp_path):
    from studies import reproduce

    header = "k1,k2,value,seconds_run\n"
    (tmp_path / "a.csv").write_text(header + "1,x,0.5,10\n2,y,0.25,11\n")
    (tmp_path / "b.csv").write_text(header + "1,x,0.5,99\n")
    assert reproduce.compare(tmp_path / "a.csv", tmp_path / "b.csv", 2) == (1, [])
    (tmp_path / "c.csv").write_text(header + "1,x,0.50000001,10\n3,z,1,1\n")
    rows, differences = reproduce.compare(tmp_path / "a.csv", tmp_path / "c.csv", 2)
    assert rows == 2 and differences == ["('1', 'x') value: folder '0.5', now '0.50000001'", "('3', 'z'): not in the folder"]
    assert reproduce.study_of(tmp_path / "studies" / "ssl" / "results" / "quick-lab") == "ssl"
    pose = tmp_path / "studies" / "pose_optimisation" / "results"
    assert reproduce.study_of(pose / "heldout-lab") == "pose_heldout"
    with pytest.raises(ValueError, match="not a results folder"):  # the pose study's other grids have no re-run
        reproduce.study_of(pose / "quick")
    folder = tmp_path / "quick-lab"
    folder.mkdir()
    (folder / "provenance.json").write_text(json.dumps({"argv": ["x", "--grid", "wer", "--batch=4"]}))
    assert reproduce._grid(folder) == "wer" and reproduce._option(folder, "--batch", 1) == "4"
    (folder / "provenance.json").write_text(json.dumps({"argv": ["x"]}))
    assert reproduce._grid(folder) == "quick" and reproduce._option(folder, "--batch", 16) == 16
    with pytest.raises(ValueError, match="not a results folder"):
        reproduce.study_of(tmp_path)


def test_staleness_unknown_commit_and_no_git(repo, tmp_path, monkeypatch):
    """Kills: an unmarked folder taken as current, an unknown commit taken as current (git's error swallowed
    as "no changes"), an exception when git is missing or the root is not a repository."""
    folder = tmp_path / "results"
    folder.mkdir()
    assert provenance.results_commit(folder) is None
    assert provenance.staleness(folder, "ssl", root=repo).startswith("commit unknown")
    (folder / "realism.json").write_text(json.dumps({"preset": "lab", "commit": ""}))  # written outside git
    assert provenance.staleness(folder, "ssl", root=repo).startswith("commit unknown")
    (folder / "realism.json").write_text(json.dumps({"preset": "lab", "commit": "deadbee"}))
    assert provenance.staleness(folder, "ssl", root=repo) == "commit unknown: deadbee is not in this repository"
    plain = tmp_path / "plain"
    plain.mkdir()
    assert provenance.staleness(folder, "ssl", root=plain) is None  # not a git repository
    monkeypatch.setenv("PATH", str(tmp_path / "empty"))  # no git at all
    assert provenance.staleness(folder, "ssl", root=repo) is None


def test_each_study_depends_on_its_own_code_and_nothing_it_cannot_see():
    """Kills: a typo in an entry path (nothing would ever be stale), the import walk stopping at the entry
    module, the CLI or the hardware counted as a study's code, a dynamic import the walk cannot follow."""
    if subprocess.run(["git", "-C", str(provenance.ROOT), "rev-parse", "HEAD"], capture_output=True).returncode:
        pytest.skip("this checkout is not a git repository")
    assert set(provenance.STUDY_RUNS) == {"ssl", "enhancement", "min_wer", "overall", "reference_selection",
                                          "pose_optimisation", "pose_heldout", "pose_selected", "streaming"}
    for study, entry in provenance.STUDY_RUNS.items():
        files = provenance.study_files(study)
        code = [f for f in files if f.endswith(".py")]
        assert entry in files and "armear_jax/__init__.py" in files and "armear_jax/stft.py" in files
        assert "armear_jax/data/mask_net_small.msgpack" in files
        assert "armear_jax/data/mask_net_small.json" in files
        assert not any(f.startswith(("armear_jax/cli/", "hardware/", "tests/")) for f in files)
        for path in code:
            text = provenance._show(provenance.ROOT, "HEAD", path)
            assert "import_module(" not in text and "__import__(" not in text, path
    for study in ("min_wer", "overall"):
        assert "studies/enhancement/run.py" in provenance.study_files(study)
    assert "studies/pose_optimisation/run.py" in provenance.study_files("reference_selection")
    with pytest.raises(ValueError, match="unknown study 'nope'"):
        provenance.study_files("nope")


def test_data_counts_when_the_code_names_it():
    """Kills: every data file counted (a causal masker shipped would stale every study), or none (a retrained
    shipped masker would leave them current)."""
    files = ["armear_jax/data/mask_net_small.msgpack", "armear_jax/data/mask_net_small.json",
             "armear_jax/data/mask_net_causal.msgpack", "armear_jax/data/speech/utt0001.ogg",
             "armear_jax/arm/data/poses.json", "armear_jax/stft.py", "armear_jax/data/README.md"]
    source = 'WEIGHTS = "mask_net_small.msgpack"\nfolder = files("armear_jax") / "data" / "speech"\n'
    assert provenance._named_data(files, source) == {
        "armear_jax/data/mask_net_small.msgpack", "armear_jax/data/mask_net_small.json",
        "armear_jax/data/speech/utt0001.ogg"}
    assert provenance._named_data(files, source + 'POSES = "poses.json"')  >= {"armear_jax/arm/data/poses.json"}


def test_a_current_summary_checks_its_claims_and_a_stale_one_does_not(tmp_path):
    """Kills: the stale header printed for current results, claims checked on stale ones, the marker read
    from somewhere other than the results' folder."""
    if shutil.which("git") is None or subprocess.run(["git", "-C", str(provenance.ROOT), "rev-parse", "HEAD"],
                                                     capture_output=True).returncode != 0:
        pytest.skip("this checkout is not a git repository")
    from studies.enhancement import run as enhancement
    from studies.enhancement.summary import summarise

    rows = [dict(speech_doa=45.0, segment=segment, noise_doa=130.0, noise="drill", snr_db=snr, device=device,
                 masks=masks, reference=16, si_sdr_db=10.0 + segment + (3.0 if device == "optim" else 0.0),
                 si_sdr_filtered_db=20.0, input_si_sdr_db=0.0, wer="" if segment == 2 else 0.1, words=10,
                 seconds=3.0, text="x")
            for segment in (0, 1, 2) for snr in (-5.0, 0.0, 5.0, 10.0) for device in enhancement.DEVICES
            for masks in (("none",) if device == "shotgun" else ("oracle", "dnn"))]
    folder = tmp_path / "results"
    folder.mkdir()
    with open(folder / "results.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=enhancement.FIELDS)
        writer.writeheader()
        writer.writerows(rows)
    head = subprocess.run(["git", "-C", str(provenance.ROOT), "rev-parse", "--short", "HEAD"], capture_output=True,
                          text=True).stdout.strip()
    (folder / "provenance.json").write_text(json.dumps({"commit": head + "+dirty"}))
    text = summarise(folder / "results.csv", tmp_path / "out")
    assert "**Stale:**" not in text and "not checked" not in text
    assert "SI-SDR, oracle masks: Optim. best (or tied) at 4 of 4 SNRs" in text
    assert "20 to 20 words per cell (min and max over the cells); 44 rows without a WER skipped" in text
    (folder / "provenance.json").unlink()
    stale = summarise(folder / "results.csv", tmp_path / "out")
    assert stale.startswith("**Stale:** commit unknown") and "Optim. best" not in stale
    assert "- not checked: results are stale (commit unknown" in stale


def test_an_ssl_reproduction_re_runs_whole_batches():
    """Kills: a partial first batch (its float32 rounding differs from the original's), more than needed."""
    from studies.reproduce import whole_batches

    assert whole_batches(1, 16) == 8 and whole_batches(8, 16) == 8 and whole_batches(9, 16) == 16
    assert whole_batches(3, 1) == 3
