"""Study plumbing: the resumable results table (`studies.store`) and the claims that keep a results folder to one
realism preset and one set of methods (`studies.folders`)."""

import csv

import pytest

from studies.store import ResultStore

FIELDS = ["case", "snr", "value"]


def test_store_resumes_without_losing_or_double_counting(tmp_path):
    store = ResultStore(tmp_path / "r.csv", FIELDS, key_size=2)
    store.add({"case": "a", "snr": 0, "value": 1.5})
    store.add({"case": "a", "snr": 5, "value": 2.5})
    store.add({"case": "a", "snr": 5, "value": 9.9})  # a repeat of a finished key is ignored
    with open(tmp_path / "r.csv", "a") as f:
        f.write("b,0")  # a torn last line: the run died mid-write
    again = ResultStore(tmp_path / "r.csv", FIELDS, key_size=2)
    assert again.done("a", 0) and again.done("a", 5) and not again.done("b", 0)
    assert [r["value"] for r in again.rows()] == ["1.5", "2.5"]
    again.add_many([{"case": "b", "snr": 0, "value": 3.0}, {"case": "a", "snr": 0, "value": 7.0}])
    with open(tmp_path / "r.csv") as f:
        rows = list(csv.DictReader(f))
    assert [(r["case"], r["snr"]) for r in rows] == [("a", "0"), ("a", "5"), ("b", "0")]
    with pytest.raises(ValueError, match="columns"):
        ResultStore(tmp_path / "r.csv", ["other", "columns"], key_size=1)


def test_realism_claim_refuses_a_folder_of_the_other_preset(tmp_path):
    import json

    from studies import folders
    from studies.min_wer import run as min_wer
    from studies.overall import run as overall
    from studies.reference_selection import run as ref_study

    assert folders.results_dir(tmp_path, "quick", "ideal") == tmp_path / "results" / "quick"
    assert folders.results_dir(tmp_path, "quick", "lab") == tmp_path / "results" / "quick-lab"
    assert ref_study.results_dir("ideal").name == "results" and ref_study.results_dir("lab").name == "results-lab"
    lab = folders.claim(tmp_path, "lab")
    assert not lab.ideal and json.loads((tmp_path / folders.MARKER).read_text())["preset"] == "lab"
    assert folders.claim(tmp_path, "lab") == lab  # the same preset resumes
    with pytest.raises(ValueError, match="realism 'lab'"):
        folders.claim(tmp_path, "ideal")
    # each study claims its folder before any work: a lab folder is refused under ideal (and vice versa)
    for start in (lambda: min_wer.run("quick", tmp_path, realism="ideal"),
                  lambda: overall.run("quick", tmp_path, realism="ideal"),
                  lambda: ref_study.run(tmp_path, realism="ideal")):
        with pytest.raises(ValueError, match="realism 'lab'"):
            start()
    assert not (tmp_path / "results.csv").exists()


def test_methods_claim_keeps_each_beamformer_and_localiser_in_its_own_folder(tmp_path):
    from studies import folders
    from studies.enhancement import run as enhancement
    from studies.ssl import run as ssl

    assert folders.method_suffix("mvdr", "mvdr") == "" and folders.method_suffix("gev", "mvdr") == "-gev"
    fresh = tmp_path / "gev"
    folders.claim_methods(fresh, {"beamformer": "gev"}, {"beamformer": "mvdr"})
    (fresh / "results.csv").write_text("x\n")
    folders.claim_methods(fresh, {"beamformer": "gev"}, {"beamformer": "mvdr"})  # the same methods resume
    with pytest.raises(ValueError, match=r"made with \{'beamformer': 'gev'\}; asked for \{'beamformer': 'mwf'\}"):
        folders.claim_methods(fresh, {"beamformer": "mwf"}, {"beamformer": "mvdr"})
    old = tmp_path / "paper_methods"  # results from before the marker existed are the paper's
    folders.claim(old, "lab")
    (old / "results.csv").write_text("x\n")
    with pytest.raises(ValueError, match="made with {'localiser': 'whitened-srp-phat'}"):
        folders.claim_methods(old, {"localiser": "gevd-music"}, {"localiser": "whitened-srp-phat"})
    assert folders.methods_of(old, {"localiser": "whitened-srp-phat"}) == {"localiser": "whitened-srp-phat"}
    # both studies claim before any work
    with pytest.raises(ValueError, match="asked for {'beamformer': 'gev'}"):
        enhancement.run("quick", old, realism="lab", beamformer="gev")
    with pytest.raises(ValueError, match="asked for {'localiser': 'gevd-music'}"):
        ssl.run("quick", old, realism="lab", localiser="gevd-music")
