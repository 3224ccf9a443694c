"""The body model resolved against a trial's own landmark names (``kinematics.map_body``).

Truth by construction: a mapping renames the model's landmarks, and every
anatomical quantity must follow the names (the same centre-of-mass weights,
rigid pairs and joint angles under any names); what cannot be mapped is
named, with the line that would map it.
"""

import numpy as np
import pytest

from kinematics import (
    JOINT_ANGLES,
    MODEL_LANDMARKS,
    RIGID_MAX_LENGTH_M,
    RIGID_PAIRS,
    BodyModel,
    com_weights,
    load_segment_table,
    map_body,
)


def test_the_model_names_map_to_themselves():
    bm = map_body(BodyModel(), MODEL_LANDMARKS)
    assert bm.missing == () and bm.notes == ()
    assert bm.index == {n: k for k, n in enumerate(MODEL_LANDMARKS)}
    assert [n for n, *_ in bm.rigid_pairs] == [n for n, _, _ in RIGID_PAIRS]
    assert [c for c, *_ in bm.joint_angles] == [c for c, *_ in JOINT_ANGLES]
    assert set(RIGID_MAX_LENGTH_M) == {n for n, _, _ in RIGID_PAIRS}  # every rigid pair has its bound


def test_heel_to_toe_is_not_a_rigid_pair():
    pairs = {frozenset((a, b)) for _, a, b in RIGID_PAIRS}
    assert frozenset(("r_heel", "r_toe")) not in pairs and frozenset(("r_ankle", "r_heel")) in pairs


@pytest.mark.parametrize("model", ["deleva", "dempster"])
def test_any_names_give_the_same_centre_of_mass_weights(model):
    lab = [f"M{k:02d}" for k in range(len(MODEL_LANDMARKS))][::-1]  # other names, in another order
    order = list(range(len(MODEL_LANDMARKS)))[::-1]
    bm = map_body(BodyModel(model=model, sex="female", landmarks=dict(zip(np.array(MODEL_LANDMARKS)[order], lab))),
                  lab)
    assert bm.missing == ()
    w_lab = com_weights(lab, bm.table)
    w_model = com_weights(MODEL_LANDMARKS, load_segment_table(sex="female", model=model))
    np.testing.assert_array_equal(w_lab, w_model[order])  # the same table, only renamed: exactly equal
    assert [(n, a, b) for n, a, b, _ in bm.rigid_pairs] == [
        (n, order.index(MODEL_LANDMARKS.index(a)), order.index(MODEL_LANDMARKS.index(b))) for n, a, b in RIGID_PAIRS]


def test_missing_landmarks_are_named_with_the_lines_that_add_them():
    names = ["vertex", "C7", "RSHO", "RElbow", "wrist_R", "chin"]
    bm = map_body(BodyModel(), names)
    assert bm.table is None
    assert bm.missing[:3] == ("head_vertex", "cervicale", "r_hip")  # in the order the segment table needs them
    lines = dict(line.split(" = ") for line in bm.suggestions)
    assert lines["head_vertex"] == '"vertex"' and lines["cervicale"] == '"C7"'
    assert lines["r_shoulder"] == '"RSHO"' and lines["r_elbow"] == '"RElbow"' and lines["r_wrist"] == '"wrist_R"'
    assert lines["l_knee"] == '"..."'  # nothing of the trial's looks like it
    assert "no centre of mass" in bm.notes[0] and 'head_vertex = "vertex"' in bm.notes[0]
    assert bm.summary()["centre_of_mass"] is False


def test_a_guess_is_made_only_when_it_is_unique():
    bm = map_body(BodyModel(), ["head", "vertex"])  # two of the trial's names could be head_vertex
    assert 'head_vertex = "..."' in bm.suggestions


def test_a_mapped_trial_has_everything():
    names = ["vertex", "neck", *MODEL_LANDMARKS[:2][1:], *MODEL_LANDMARKS[3:], "r_ear"]
    bm = map_body(BodyModel(landmarks={"head_vertex": "vertex", "cervicale": "neck"}), names)
    assert bm.table is not None and bm.missing == () and bm.notes == ()
    assert bm.table["head"].origin == ("vertex",) and bm.table["trunk"].origin == ("neck",)
    assert "r_ear" not in bm.index.values() and names.index("r_ear") not in [a for _, a, _, _ in bm.rigid_pairs]
    assert bm.summary()["landmarks"] == {"head_vertex": "vertex", "cervicale": "neck"}


def test_model_none_assumes_no_anatomy():
    bm = map_body(BodyModel(model="none"), MODEL_LANDMARKS)  # even with the model's own names
    assert bm.table is None and bm.rigid_pairs == () and bm.joint_angles == () and bm.index == {}
    assert bm.missing == () and "no anatomy" in bm.notes[0]


def test_no_rigid_pairs_is_said():
    bm = map_body(BodyModel(), ["nose", "tail_base", "tail_tip"])
    assert bm.rigid_pairs == () and any("no rigid pairs" in n for n in bm.notes)
    assert bm.summary()["rigid_pairs"] == []


@pytest.mark.parametrize("kwargs, match", [
    ({"model": "giraffe"}, "model: expected one of deleva, dempster, none, got 'giraffe'"),
    ({"sex": "f"}, "sex: expected 'male' or 'female', got 'f'"),
    ({"landmarks": {"head_vertx": "v"}}, "'head_vertx' is not a landmark of the body model .*did you mean head_vertex"),
    ({"landmarks": {"chin": ""}}, "landmarks: chin: expected a non-empty landmark name"),
    ({"landmarks": {"chin": "a", "navel": "a"}}, "chin and navel both map to 'a'"),
    ({"model": "none", "landmarks": {"chin": "a"}}, 'model = "none" assumes no anatomy'),
])
def test_bad_body_models(kwargs, match):
    with pytest.raises(ValueError, match=match):
        BodyModel(**kwargs)


@pytest.mark.parametrize("body, names, match", [
    (BodyModel(landmarks={"chin": "kinn"}), ["chin2"], r"chin = 'kinn': 'kinn' is not among the trial's landmarks"),
    (BodyModel(landmarks={"cervicale": "chin"}), ["chin"], "chin and cervicale would both be the trial's 'chin'"),
])
def test_bad_mappings_for_a_trial(body, names, match):
    with pytest.raises(ValueError, match=match):
        map_body(body, names)


def test_bad_types():
    with pytest.raises(TypeError, match="body: expected a BodyModel"):
        map_body({"model": "deleva"}, ["a"])
    with pytest.raises(TypeError, match="landmarks: expected a sequence of landmark names, got a str"):
        map_body(BodyModel(), "chin")
