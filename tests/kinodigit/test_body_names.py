"""A trial named by its lab: ``kinodigit synth --names``, then ``run`` with and without ``[body.landmarks]``.

The renamed trial is the small synthetic trial with other names for four
landmarks (the same frames, the same clicks): with the mapping, every output
is the default-named trial's under the new names, byte for byte; without it,
the run still writes every 2-D and 3-D output, leaves the centre of mass
out, exits 0 and says on one line what to add.
"""

import csv
import json
import shutil

from kinodigit import load_truth, read_trial, write_seeds
from kinodigit.simulated_operator import simulated_clicks
from kinodigit.cli import main

from .conftest import SMALL

NAMES = {"head_vertex": "vertex", "cervicale": "neck", "suprasternale": "jugular", "l_toe": "LTOE"}
OUTPUTS = ("tracks2d.csv", "points3d.csv", "kinematics.csv")


def _synth_args(settings):
    w, h = settings.image_size
    return ["--image-size", str(w), str(h), "--duration-s", str(settings.duration_s), "--fps", str(settings.fps),
            "--seed", str(settings.seed)]


def _renamed(data: bytes) -> bytes:
    for old, new in NAMES.items():
        data = data.replace(f",{old},".encode(), f",{new},".encode())
    return data


def test_a_lab_named_trial_runs_to_the_end_with_and_without_its_mapping(small_trial, tmp_path, capsys):
    names = tmp_path / "names.toml"
    names.write_text("".join(f'{k} = "{v}"\n' for k, v in NAMES.items()))
    lab = tmp_path / "lab"
    assert main(["-q", "synth", str(lab), "--names", str(names), *_synth_args(SMALL)]) == 0
    spec = read_trial(lab)
    assert spec.landmarks[0] == "vertex" and spec.body.mapping == NAMES
    truth = load_truth(lab)
    assert truth.landmarks[2] == "neck"
    write_seeds(lab, simulated_clicks(truth.points2d_px, truth.visible, click_sigma_px=0.5, seed=1), spec)

    assert main(["-q", "run", str(small_trial)]) == 0
    assert main(["-q", "run", str(lab)]) == 0
    for name in OUTPUTS:  # the same trial under other names: the same results
        assert (lab / "out" / name).read_bytes() == _renamed((small_trial / "out" / name).read_bytes()), name
    summary = json.loads((lab / "out" / "summary.json").read_text())
    assert summary["body"]["landmarks"] == NAMES and summary["body"]["centre_of_mass"] is True
    assert len(summary["body"]["rigid_pairs"]) == 20  # every rigid pair, under the lab's names
    assert ["neck", "jugular"] in [p["landmarks"] for p in summary["body"]["rigid_pairs"]]

    unmapped = tmp_path / "unmapped"
    shutil.copytree(lab, unmapped)
    text = (unmapped / "trial.toml").read_text()
    (unmapped / "trial.toml").write_text(text[:text.index("[body]")])
    shutil.rmtree(unmapped / "out")
    capsys.readouterr()
    assert main(["-q", "run", str(unmapped)]) == 0  # the run did what it could
    err = capsys.readouterr().err
    notes = [line for line in err.splitlines() if line.startswith("kinodigit: note:")]
    assert len(notes) == 1 and "head_vertex, cervicale" in notes[0]
    assert 'head_vertex = "vertex"; cervicale = "neck"' in notes[0] and "Traceback" not in err
    with open(unmapped / "out" / "kinematics.csv", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    assert rows and all(r["com_x_m"] == "" for r in rows)  # no centre of mass, and said so
    assert any(r["r_elbow_deg"] for r in rows)  # the joint angles the trial has are still there
    points = (unmapped / "out" / "points3d.csv").read_bytes()
    mapped = (lab / "out" / "points3d.csv").read_bytes()
    assert points == mapped  # the 3-D points do not depend on the body model
    summary = json.loads((unmapped / "out" / "summary.json").read_text())
    assert summary["body"]["missing"][:2] == ["head_vertex", "cervicale"]
    assert 'head_vertex = "vertex"' in summary["body"]["add_to_body_landmarks"]
