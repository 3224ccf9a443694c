"""Body model tables, CoM weights, the segment-length check, quantities and their uncertainty."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from kinematics import (
    body_com,
    check_segment_lengths,
    com_weights,
    distance,
    first_order,
    joint_angle,
    load_segment_table,
    path_components,
    release_parameters,
    segment_angles,
    state_covariance,
    smooth,
    smoothing_operators,
    worst_case,
)

LANDMARKS = (
    "head_vertex", "chin", "cervicale", "suprasternale", "navel", "r_shoulder", "l_shoulder", "r_elbow", "l_elbow",
    "r_wrist", "l_wrist", "r_hand", "l_hand", "r_hip", "l_hip", "r_knee", "l_knee", "r_ankle", "l_ankle",
    "r_heel", "l_heel", "r_toe", "l_toe",
)


@pytest.mark.parametrize("model, sex, n, total", [
    ("deleva", "male", 14, 1.0), ("deleva", "female", 14, 0.9999), ("dempster", "male", 13, 1.0),
])
def test_tables_and_their_landmarks(model, sex, n, total):
    t = load_segment_table(sex=sex, model=model)
    assert len(t) == n
    assert_allclose(t.total_mass_fraction, total, atol=1e-9)  # as published (rounded to 0.01 %)
    assert set(t.landmarks) <= set(LANDMARKS)


def test_dempster_values_as_published():
    t = load_segment_table(sex="male", model="dempster")
    assert (t["r_thigh"].mass_fraction, t["r_thigh"].com_fraction) == (0.1, 0.433)
    thn = t["trunk_head_neck"]
    assert thn.origin == ("r_hip", "l_hip") and thn.other == ("r_shoulder", "l_shoulder") and thn.com_fraction == 0.66


@pytest.mark.parametrize("model", ["deleva", "dempster"])
def test_com_weights_are_the_linear_map(model):
    rng = np.random.default_rng(0)
    pts = rng.normal(size=(5, len(LANDMARKS), 3))
    t = load_segment_table(sex="female", model=model)
    w = com_weights(LANDMARKS, t)
    assert_allclose(w.sum(), 1.0, atol=1e-12)
    assert_allclose(np.einsum("k,tki->ti", w, pts), body_com(pts, LANDMARKS, t), atol=1e-12)
    assert w[LANDMARKS.index("chin")] == 0.0


def test_missing_segment_landmarks_are_named():
    with pytest.raises(ValueError, match="r_toe"):
        body_com(np.zeros((1, 22, 3)), LANDMARKS[:-2] + ("x",), load_segment_table(sex="male"))


def test_segment_length_check_flags_the_papers_problem():
    # a forearm of 0.286 m digitized with 3 mm noise, and two frames off by 15 % (the paper's Table 3)
    rng = np.random.default_rng(3)
    T = 40
    elbow = rng.normal(0, 0.1, (T, 3))
    u = rng.normal(size=(T, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    wrist = elbow + 0.286 * u + rng.normal(0, 0.003, (T, 3))
    wrist[[7, 21]] += 0.043 * u[[7, 21]]
    chk = check_segment_lengths(np.stack([elbow, wrist], axis=1), ["r_elbow", "r_wrist"])
    assert np.flatnonzero(chk.flagged_frames).tolist() == [7, 21]
    assert_allclose(chk.reference_m[0], 0.286, atol=0.003)  # the median ignores the bad frames


def test_path_components_on_a_helix_and_their_sigma():
    # uniform circular motion r = 1.5 m, w = 4 rad/s, plus a constant tangential push
    v = np.array([[0.0, 6.0, 0.0]])
    a = np.array([[-24.0, 2.0, 0.0]])
    pc = path_components(v, a)
    assert_allclose([pc.speed_m_s[0], pc.tangential_m_s2[0], pc.normal_m_s2[0], pc.radius_m[0]], [6, 2, 24, 1.5])
    rng = np.random.default_rng(1)
    cov = np.diag([0.01, 0.02, 0.01, 0.3, 0.2, 0.1])
    pc = path_components(v, a, cov_va=cov[None])
    samples = rng.multivariate_normal(np.r_[v[0], a[0]], cov, 20000)
    mc = path_components(samples[:, :3], samples[:, 3:])
    # first order vs Monte Carlo for small errors: within 5 %
    for got, s in ((pc.sigma_speed_m_s, mc.speed_m_s), (pc.sigma_normal_m_s2, mc.normal_m_s2), (pc.sigma_radius_m, mc.radius_m)):
        assert_allclose(got[0], np.std(s), rtol=0.05)


def test_angles_distances_and_release():
    assert_allclose(joint_angle([1.0, 0, 0], [0, 0, 0], [1.0, 1.0, 0])[0], 45.0)
    e, _, az, _ = segment_angles([0.0, 0, 0], [1.0, 1.0, np.sqrt(2)])
    assert_allclose([e, az], [45.0, 45.0])
    d, s = distance([0.0, 0, 0], [0.0, 0, 2.0], cov_a=np.eye(3) * 1e-6, cov_b=np.eye(3) * 3e-6)
    assert_allclose([d, s], [2.0, 2e-3], rtol=1e-6)  # only the along-line variance counts
    t = np.arange(50) / 100.0
    p = np.c_[t, 0 * t, 1.0 + t]
    v = np.c_[np.ones(50), 0 * t, 1.0 + 10 * np.exp(-((t - 0.3) ** 2) / 0.001)]
    r = release_parameters(p, v)
    assert r.frame == 30 and abs(r.angle_deg - np.degrees(np.arctan2(11.0, 1.0))) < 1e-9
    r = release_parameters(p, v, frame=10, state_cov=np.tile(np.eye(6) * 1e-4, (50, 1, 1)))
    assert r.frame == 10 and r.sigma_height_m == pytest.approx(0.01)


def test_paper_worst_case_bound_exceeds_rss():
    f = lambda x: x[..., 0] * x[..., 1] + x[..., 2]
    x = np.array([2.0, 3.0, 1.0])
    _, bound = worst_case(f, x, np.array([0.1, 0.1, 0.1]))
    _, rss = first_order(f, x, np.eye(3) * 0.01)
    assert_allclose(bound, 0.6, rtol=1e-6) and bound > rss


@pytest.mark.parametrize("method, opts", [("butterworth", {"cutoff_hz": 8.0}), ("spline", {"lam": 20.0}), ("gram", {})])
def test_state_covariance_against_monte_carlo(method, opts):
    rng = np.random.default_rng(2)
    T, fps = 60, 100.0
    sig = 0.002
    truth = np.zeros((T, 1, 3))
    runs = smooth(rng.normal(0, sig, (T, 400, 3)), fps=fps, method=method, **opts).velocity  # 400 noisy copies
    s = smooth(truth, fps=fps, method=method, **opts)
    cp = s.params.get("column_params")
    S = state_covariance(np.tile(np.eye(3) * sig**2, (T, 1, 1, 1)), fps=fps, method=method, column_params=cp)
    mc = np.std(runs[:, :, 0], axis=1)
    # propagated velocity sigma vs 400 Monte Carlo runs: within 15 % (sampling error ~ 3.5 %)
    assert_allclose(np.sqrt(S[:, 0, 3, 3]), mc, rtol=0.15)


@pytest.mark.parametrize("method, param, rtol", [
    ("gram", None, 1e-12),  # a 5-point window: the banded form is exact
    ("butterworth", 8.0, 1e-12),  # IIR, decays to round-off within the local run
    ("spline", 10.5, 1e-9),  # GCV lambdas of a 1 mm-noise trajectory: responses below 1e-9 in 64-128 frames
    ("quintic", 282.0, 1e-9),
])
def test_state_covariance_of_long_runs_is_the_dense_result_in_bounded_memory(method, param, rtol, monkeypatch):
    """Runs longer than the banded threshold: the same covariances as the exact L x L operators."""
    import kinematics.uncertainty as U

    rng = np.random.default_rng(4)
    A = rng.normal(size=(900, 2, 3, 3))
    cov = np.einsum("tkab,tkcb->tkac", A, A) * 1e-6  # random positive definite covariances, m^2
    cov[400, 1] = np.nan  # two runs for landmark 1
    cp = None if param is None else np.full((2, 3), param)
    monkeypatch.setattr(U, "_BANDED_FROM", 10**9)
    dense = U.state_covariance(cov, fps=100.0, method=method, column_params=cp)
    monkeypatch.setattr(U, "_BANDED_FROM", 128)
    made = []
    real = U.smoothing_operators
    monkeypatch.setattr(U, "smoothing_operators", lambda n, **kw: made.append(n) or real(n, **kw))
    banded = U.state_covariance(cov, fps=100.0, method=method, column_params=cp)
    assert max(made) < 900  # never the run's own L x L operators
    scale = np.nanmax(np.abs(dense), axis=0, keepdims=True)  # per landmark and entry, over the frames
    assert_allclose(banded / scale, dense / scale, atol=rtol, equal_nan=True)


def test_state_covariance_of_long_runs_with_a_lambda_per_coordinate(monkeypatch):
    """Coordinates whose responses need different local lengths (and one without a lambda) share one."""
    import kinematics.uncertainty as U

    rng = np.random.default_rng(5)
    A = rng.normal(size=(700, 1, 3, 3))
    cov = np.einsum("tkab,tkcb->tkac", A, A) * 1e-6
    cp = np.array([[10.5, 1e4, np.nan]])  # a narrow and a wide cubic-spline response, and no lambda
    monkeypatch.setattr(U, "_BANDED_FROM", 10**9)
    dense = U.state_covariance(cov, fps=100.0, method="spline", column_params=cp)
    monkeypatch.setattr(U, "_BANDED_FROM", 96)
    banded = U.state_covariance(cov, fps=100.0, method="spline", column_params=cp)
    assert np.isnan(banded[:, 0, 2, 2]).all() and np.isfinite(banded[:, 0, 0, 0]).all()
    ok = np.isfinite(dense)
    assert (np.isfinite(banded) == ok).all()
    scale = np.broadcast_to(np.max(np.abs(np.where(ok, dense, 0.0)), axis=0, keepdims=True), dense.shape)
    assert_allclose(banded[ok] / scale[ok], dense[ok] / scale[ok], atol=1e-9)


def test_state_covariance_in_float32_is_the_float64_result_rounded():
    rng = np.random.default_rng(6)
    A = rng.normal(size=(60, 2, 3, 3))
    cov = np.einsum("tkab,tkcb->tkac", A, A) * 1e-6
    cov[20, 1] = np.nan
    full = state_covariance(cov, fps=100.0, method="gram", window=5, polyorder=2)
    half = state_covariance(cov, fps=100.0, method="gram", window=5, polyorder=2, dtype=np.float32)
    assert half.dtype == np.float32 and full.dtype == np.float64
    assert (np.isnan(half) == np.isnan(full)).all()
    # computed in float64 and rounded once: within float32's half-ulp (6e-8 relative) of each entry
    assert_allclose(half, full, rtol=6e-8, atol=0, equal_nan=True)


def test_state_covariance_dtype_must_be_a_float():
    with pytest.raises(TypeError, match="dtype: expected a float dtype"):
        state_covariance(np.tile(np.eye(3), (10, 1, 1, 1)), fps=100.0, method="gram", dtype=np.int32)


@pytest.mark.parametrize("method, order, n, lam", [
    ("spline", 2, 5, 3.0),  # the shortest run a cubic fits
    ("spline", 2, 60, 10.5),
    ("quintic", 3, 300, 282.0),
    ("quintic", 3, 1024, 1e6),  # the longest local run of the banded state covariance
])
def test_spline_operators_are_the_spline_applied_to_unit_impulses(method, order, n, lam):
    """The operators built from the basis equal smoothing the identity (column i: the response to frame i)."""
    import warnings

    from kinematics import smoothing_spline

    M = smoothing_operators(n, fps=100.0, method=method, param=lam)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        s = smoothing_spline(np.eye(n), fps=100.0, order=order, lam=lam)
    want = np.stack([s.position, s.velocity, s.acceleration])
    scale = np.abs(want).max(axis=(1, 2), keepdims=True)
    # two orders of the same products: round-off of the n x n sums, relative to each output's largest weight
    assert_allclose(M / scale, want / scale, atol=1e-10, rtol=0)
