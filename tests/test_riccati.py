"""Tests of autopilot.control.riccati (CARE, eqs. (18)-(19) of the paper) and its C kernel."""
from __future__ import annotations

import numpy as np
import pytest

from autopilot.control import riccati
from autopilot.control.riccati import (
    CareSolver,
    is_stabilising,
    nk_solve_numpy,
    solve_care_scipy,
)

try:
    from autopilot.control import _care
except ImportError:  # extension not built
    _care = None

needs_c = pytest.mark.skipif(_care is None, reason="C extension autopilot.control._care not built")

# 4-state AUV depth-plane model (states w, q, theta, z), nominal speed U = 1.6336 m/s
A_DEPTH = np.array(
    [
        [-0.32793, -0.25793, 0.00759, 0.0],
        [0.26720, -0.88385, -0.06554, 0.0],
        [0.0, 1.0, 0.0, 0.0],
        [1.0, 0.0, -1.6336, 0.0],
    ]
)
B_DEPTH = np.array([[-0.09937], [-0.16143], [0.0], [0.0]])
Q_DEPTH = np.diag([1.0, 1.0, 10.0, 0.1])
R_DEPTH = np.array([[1.0]])


def depth_a(s: float) -> np.ndarray:
    """Depth matrix with the speed-dependent entries (hydrodynamic block and -U) scaled by s."""
    a = A_DEPTH.copy()
    a[:2, :2] *= s
    a[3, 2] *= s
    return a


def rel_err(p: np.ndarray, p_ref: np.ndarray) -> float:
    return float(np.max(np.abs(p - p_ref)) / np.max(np.abs(p_ref)))


def random_system(rng: np.random.Generator, n: int, m: int, max_cond_p: float = 1e4):
    """Random stabilisable (controllable) system with 1..n unstable eigenvalues, Q > 0, R > 0.

    Systems whose Riccati solution has cond(P) > max_cond_p are redrawn: there the round-off floor of the
    Lyapunov solves (~cond * eps) sits above tol = 1e-12 and the residual (normalised by ||Q||, not by
    ||P||^2) above 1e-9, so the fast path rightly declines and SciPy answers (see the ill-conditioned test).
    """
    while True:
        a = rng.standard_normal((n, n)) / np.sqrt(n)
        a += (rng.uniform(0.2, 1.0) - np.max(np.linalg.eigvals(a).real)) * np.eye(n)
        b = rng.standard_normal((n, m))
        ctrb = np.hstack([np.linalg.matrix_power(a, i) @ b for i in range(n)])
        sv = np.linalg.svd(ctrb, compute_uv=False)
        if np.linalg.matrix_rank(ctrb) < n or sv[-1] < 1e-3 * sv[0]:
            continue
        lq = rng.standard_normal((n, n)) / np.sqrt(n)
        q = lq @ lq.T + 0.5 * np.eye(n)
        lr = rng.standard_normal((m, m)) / np.sqrt(m)
        r = lr @ lr.T + 0.5 * np.eye(m)
        if np.linalg.cond(solve_care_scipy(a, b, q, r)) > max_cond_p:
            continue
        assert np.max(np.linalg.eigvals(a).real) > 0.0
        return a, b, q, r


def random_cases(seed: int, count: int):
    rng = np.random.default_rng(seed)
    for _ in range(count):
        n = int(rng.integers(2, 7))
        m = int(rng.integers(1, 3))
        yield rng, random_system(rng, n, m)


# ---------------------------------------------------------------------------------------- (a) vs SciPy


@pytest.mark.parametrize("use_kernel", [True, False], ids=["default-kernel", "numpy"])
def test_random_systems_match_scipy(use_kernel: bool) -> None:
    count = 0
    for rng, (a, b, q, r) in random_cases(seed=20240518, count=60):
        solver = CareSolver(q, r, use_kernel=use_kernel)
        p0, k0 = solver.solve(a, b)
        assert solver.last_path == "scipy"
        assert rel_err(p0, solve_care_scipy(a, b, q, r)) == 0.0
        assert is_stabilising(a, b, k0)

        a2 = a * (1.0 + 1e-2 * rng.standard_normal(a.shape))
        p, k = solver.solve(a2, b)
        p_ref = solve_care_scipy(a2, b, q, r)
        assert solver.last_path == "fast", (solver.last_status, solver.last_residual)
        assert rel_err(p, p_ref) <= 1e-8
        assert np.allclose(k, np.linalg.solve(r, b.T @ p), rtol=1e-12, atol=1e-12)
        assert is_stabilising(a2, b, k)
        assert solver.fast_solves == 1 and solver.fallback_solves == 1
        count += 1
    assert count >= 50


def test_ill_conditioned_random_systems_still_correct() -> None:
    """cond(P) up to ~1e6: whichever path answers, the answer is SciPy's and stabilising."""
    rng = np.random.default_rng(11)
    paths = set()
    for _ in range(20):
        n = int(rng.integers(2, 7))
        a, b, q, r = random_system(rng, n, int(rng.integers(1, 3)), max_cond_p=1e6)
        solver = CareSolver(q, r)
        solver.solve(a, b)
        a2 = a * (1.0 + 1e-2 * rng.standard_normal(a.shape))
        p, k = solver.solve(a2, b)
        paths.add(solver.last_path)
        assert is_stabilising(a2, b, k)
        assert rel_err(p, solve_care_scipy(a2, b, q, r)) <= 1e-8
    assert "fast" in paths


# ---------------------------------------------------------------------------------------- (b) AUV depth


def test_depth_model_sequence_matches_scipy() -> None:
    solver = CareSolver(Q_DEPTH, R_DEPTH)
    worst = 0.0
    for i in range(200):
        s = 1.0 + 0.2 * np.sin(2.0 * np.pi * i / 200.0)  # speed factor 0.8 .. 1.2
        a = depth_a(s)
        p, k = solver.solve(a, B_DEPTH)
        p_ref = solve_care_scipy(a, B_DEPTH, Q_DEPTH, R_DEPTH)
        worst = max(worst, rel_err(p, p_ref))
        assert is_stabilising(a, B_DEPTH, k)
        assert solver.last_path == ("scipy" if i == 0 else "fast")
    assert worst <= 1e-8
    assert solver.fallback_solves == 1
    assert solver.fast_solves == 199


def test_returned_arrays_are_independent_of_warm_start() -> None:
    solver = CareSolver(Q_DEPTH, R_DEPTH)
    solver.solve(A_DEPTH, B_DEPTH)
    p, k = solver.solve(depth_a(1.01), B_DEPTH)
    p_keep, k_keep = p.copy(), k.copy()
    p[...] = 1e6
    k[...] = -1e6
    p2, k2 = solver.solve(depth_a(1.01), B_DEPTH)
    assert solver.last_path == "fast"
    assert np.allclose(p2, p_keep, rtol=1e-12) and np.allclose(k2, k_keep, rtol=1e-12)


def test_reset_forces_scipy_and_non_contiguous_input_still_fast() -> None:
    solver = CareSolver(Q_DEPTH, R_DEPTH)
    solver.solve(A_DEPTH, B_DEPTH)
    solver.reset()
    solver.solve(A_DEPTH, B_DEPTH)
    assert solver.last_path == "scipy" and solver.fallback_solves == 2
    a_f = np.asfortranarray(depth_a(0.95))
    b_f = np.asfortranarray(B_DEPTH)
    p, _ = solver.solve(a_f, b_f)
    assert solver.last_path == "fast"
    assert rel_err(p, solve_care_scipy(depth_a(0.95), B_DEPTH, Q_DEPTH, R_DEPTH)) <= 1e-8


# ---------------------------------------------------------------------------------------- (c) bad warm start


@pytest.mark.parametrize("use_kernel", [True, False], ids=["default-kernel", "numpy"])
def test_sign_flipped_warm_start_depth(use_kernel: bool) -> None:
    solver = CareSolver(Q_DEPTH, R_DEPTH, use_kernel=use_kernel)
    solver.solve(-A_DEPTH, B_DEPTH)  # warm start from sign-flipped dynamics
    p, k = solver.solve(A_DEPTH, B_DEPTH)
    assert is_stabilising(A_DEPTH, B_DEPTH, k)
    assert rel_err(p, solve_care_scipy(A_DEPTH, B_DEPTH, Q_DEPTH, R_DEPTH)) <= 1e-8


@pytest.mark.parametrize("use_kernel", [True, False], ids=["default-kernel", "numpy"])
def test_anti_stabilising_are_solution_is_rejected(use_kernel: bool) -> None:
    """-P_stab(-A) solves the ARE of A exactly but is anti-stabilising: an uncertified Newton
    iteration would accept it at once (zero residual). The Cholesky certificate must reject it."""
    p_anti = -solve_care_scipy(-A_DEPTH, B_DEPTH, Q_DEPTH, R_DEPTH)
    k_anti = np.linalg.solve(R_DEPTH, B_DEPTH.T @ p_anti)
    assert not is_stabilising(A_DEPTH, B_DEPTH, k_anti)
    g = B_DEPTH.T @ p_anti
    res = A_DEPTH.T @ p_anti + p_anti @ A_DEPTH - g.T @ np.linalg.solve(R_DEPTH, g) + Q_DEPTH
    assert np.max(np.abs(res)) < 1e-14 * np.max(np.abs(p_anti)) ** 2  # a solution of the ARE (to round-off)

    solver = CareSolver(Q_DEPTH, R_DEPTH, use_kernel=use_kernel)
    solver.set_warm_start(p_anti)
    p, k = solver.solve(A_DEPTH, B_DEPTH)
    assert solver.last_status == riccati.STATUS_NOT_STABILISING
    assert solver.last_path == "scipy"
    assert is_stabilising(A_DEPTH, B_DEPTH, k)
    assert rel_err(p, solve_care_scipy(A_DEPTH, B_DEPTH, Q_DEPTH, R_DEPTH)) <= 1e-8


@pytest.mark.parametrize("use_kernel", [True, False], ids=["default-kernel", "numpy"])
def test_bad_warm_starts_random(use_kernel: bool) -> None:
    rejected = 0
    for _rng, (a, b, q, r) in random_cases(seed=7, count=30):
        rinv = np.linalg.inv(r)
        for p_bad in (
            solve_care_scipy(-a, b, q, r),  # P of the sign-flipped system
            -solve_care_scipy(-a, b, q, r),  # anti-stabilising ARE solution
        ):
            k_bad = rinv @ b.T @ p_bad
            solver = CareSolver(q, r, use_kernel=use_kernel)
            solver.set_warm_start(p_bad)
            p, k = solver.solve(a, b)
            assert is_stabilising(a, b, k)
            assert rel_err(p, solve_care_scipy(a, b, q, r)) <= 1e-8
            if np.max(np.linalg.eigvals(a - b @ k_bad).real) > 1e-6:
                # a non-stabilising warm start can never be certified in the first iteration
                assert solver.last_status in (riccati.STATUS_NOT_STABILISING, riccati.STATUS_SINGULAR)
                assert solver.last_path == "scipy"
                rejected += 1
    assert rejected >= 30


def test_unstabilisable_system_raises_runtime_error() -> None:
    a = np.diag([1.0, -1.0])
    b = np.array([[0.0], [1.0]])  # unstable mode not controllable
    solver = CareSolver(np.eye(2), np.eye(1))
    with pytest.raises(RuntimeError, match="stabilising"):
        solver.solve(a, b)
    assert not solver.has_warm_start


# ---------------------------------------------------------------------------------------- (d) C vs numpy


@needs_c
def test_c_and_numpy_kernels_agree() -> None:
    for rng, (a, b, q, r) in random_cases(seed=99, count=40):
        rinv = np.ascontiguousarray(np.linalg.inv(r))
        rinv = 0.5 * (rinv + rinv.T)
        p_ref = solve_care_scipy(a, b, q, r)
        a2 = np.ascontiguousarray(a * (1.0 + 1e-2 * rng.standard_normal(a.shape)))
        p_c, p_np = p_ref.copy(), p_ref.copy()
        k_c, k_np = np.zeros((b.shape[1], a.shape[0])), np.zeros((b.shape[1], a.shape[0]))
        st_c, it_c, res_c = _care.nk_solve(a2, b, q, rinv, p_c, 8, 1e-12, k_c)
        st_np, it_np, res_np = nk_solve_numpy(a2, b, q, rinv, p_np, 8, 1e-12, k_np)
        assert st_c == st_np == 0
        assert abs(it_c - it_np) <= 1
        assert rel_err(p_c, p_np) <= 1e-11
        assert np.allclose(k_c, k_np, rtol=1e-10, atol=1e-12)
        assert res_c <= 1e-11 and res_np <= 1e-11
        assert rel_err(p_c, solve_care_scipy(a2, b, q, r)) <= 1e-8


@needs_c
def test_solver_kernel_selection(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("AUV_CARE_NO_KERNEL", raising=False)
    assert CareSolver(Q_DEPTH, R_DEPTH).kernel == "c"
    assert CareSolver(Q_DEPTH, R_DEPTH, use_kernel=False).kernel == "numpy"
    monkeypatch.setenv("AUV_CARE_NO_KERNEL", "1")
    assert CareSolver(Q_DEPTH, R_DEPTH).kernel == "numpy"
    monkeypatch.setenv("AUV_CARE_NO_KERNEL", "0")
    assert CareSolver(Q_DEPTH, R_DEPTH).kernel == "c"
    assert CareSolver(np.eye(9), R_DEPTH).kernel == "numpy"  # beyond the kernel's fixed size


def test_both_solvers_agree_on_depth_sequence() -> None:
    fast = CareSolver(Q_DEPTH, R_DEPTH)
    slow = CareSolver(Q_DEPTH, R_DEPTH, use_kernel=False)
    assert slow.kernel == "numpy"
    for i in range(40):
        a = depth_a(1.0 + 0.2 * np.sin(0.1 * i))
        p1, k1 = fast.solve(a, B_DEPTH)
        p2, k2 = slow.solve(a, B_DEPTH)
        assert fast.last_path == slow.last_path
        assert rel_err(p1, p2) <= 1e-11
        assert np.allclose(k1, k2, rtol=1e-10, atol=1e-13)


@needs_c
def test_c_kernel_status_codes() -> None:
    rinv = np.ones((1, 1))
    p_stab = solve_care_scipy(A_DEPTH, B_DEPTH, Q_DEPTH, R_DEPTH)
    p = p_stab.copy()
    st, it, res = _care.nk_solve(A_DEPTH, B_DEPTH, Q_DEPTH, rinv, p, 8, 1e-12)
    assert st == _care.OK == 0 and 1 <= it <= 3 and res < 1e-12
    # not stabilising: P untouched
    p_bad = -solve_care_scipy(-A_DEPTH, B_DEPTH, Q_DEPTH, R_DEPTH)
    p = p_bad.copy()
    st, it, _ = _care.nk_solve(A_DEPTH, B_DEPTH, Q_DEPTH, rinv, p, 8, 1e-12)
    assert st == _care.NOT_STABILISING == 1 and it == 1
    assert np.array_equal(p, p_bad)
    # singular: P = 0 gives K = 0 and A has an eigenvalue at 0 (the depth integrator)
    p = np.zeros((4, 4))
    st, _, _ = _care.nk_solve(A_DEPTH, B_DEPTH, Q_DEPTH, rinv, p, 8, 1e-12)
    assert st == _care.SINGULAR == 2
    assert not p.any()
    # no convergence: one iteration from a perturbed start with a zero tolerance
    p = p_stab * 1.05
    st, it, _ = _care.nk_solve(A_DEPTH, B_DEPTH, Q_DEPTH, rinv, p, 1, 0.0)
    assert st == _care.NO_CONVERGENCE == 3 and it == 1
    assert np.array_equal(p, p_stab * 1.05)


# ---------------------------------------------------------------------------------------- (e) bad input


@pytest.mark.parametrize(
    "q",
    [
        np.diag([1.0, 1.0, 10.0, 0.0]),  # only semi-definite
        np.diag([1.0, -1.0, 10.0, 0.1]),  # indefinite
        np.ones((4, 3)),  # not square
        np.ones((2, 2, 2)),  # not 2-D
        np.array([[1.0, 0.5], [0.0, 1.0]]),  # not symmetric
        np.array([[1.0, np.nan], [np.nan, 1.0]]),  # not finite
        np.zeros((0, 0)),
        "not a matrix",
    ],
)
def test_bad_q_raises_value_error(q: object) -> None:
    with pytest.raises(ValueError, match="q must"):
        CareSolver(q, R_DEPTH)


@pytest.mark.parametrize("r", [np.array([[0.0]]), np.array([[-1.0]]), np.ones((1, 2)), np.ones((2, 2))])
def test_bad_r_raises_value_error(r: np.ndarray) -> None:
    with pytest.raises(ValueError, match="r must"):
        CareSolver(Q_DEPTH, r)


def test_bad_options_raise_value_error() -> None:
    with pytest.raises(ValueError):
        CareSolver(Q_DEPTH, R_DEPTH, max_iter=0)
    with pytest.raises(ValueError):
        CareSolver(Q_DEPTH, R_DEPTH, tol=-1.0)
    with pytest.raises(ValueError):
        CareSolver(Q_DEPTH, R_DEPTH, residual_tol=0.0)
    with pytest.raises(ValueError):
        CareSolver(Q_DEPTH, R_DEPTH).set_warm_start(np.eye(3))


def test_solve_rejects_bad_a_b_shapes() -> None:
    solver = CareSolver(Q_DEPTH, R_DEPTH)
    with pytest.raises(ValueError):
        solver.solve(A_DEPTH, B_DEPTH.ravel())
    with pytest.raises(ValueError):
        solver.solve(A_DEPTH[:3, :3], B_DEPTH[:3])
    solver.solve(A_DEPTH, B_DEPTH)
    with pytest.raises(ValueError):  # also once a warm start exists
        solver.solve(A_DEPTH, np.hstack([B_DEPTH, B_DEPTH]))
    assert solver.fallback_solves == 1


def test_scalar_r_accepted() -> None:
    p, k = CareSolver(Q_DEPTH, 1.0).solve(A_DEPTH, B_DEPTH)
    assert k.shape == (1, 4) and is_stabilising(A_DEPTH, B_DEPTH, k)


def _good_args():
    return [A_DEPTH.copy(), B_DEPTH.copy(), Q_DEPTH.copy(), np.ones((1, 1)), np.eye(4)]


@needs_c
@pytest.mark.parametrize(
    ("index", "value", "exc"),
    [
        (0, np.zeros((4, 3)), ValueError),  # A not square
        (0, np.zeros((9, 9)), ValueError),  # n > MAX_N
        (0, np.zeros(16), ValueError),  # 1-D
        (0, np.zeros((4, 4, 1)), ValueError),  # 3-D
        (0, np.zeros((0, 0)), ValueError),  # empty
        (1, np.zeros((3, 1)), ValueError),  # B wrong rows
        (1, np.zeros((4, 9)), ValueError),  # m > MAX_M
        (2, np.eye(3), ValueError),  # Q mismatch
        (3, np.eye(2), ValueError),  # Rinv mismatch
        (4, np.eye(5), ValueError),  # P mismatch
        (0, np.asfortranarray(A_DEPTH), ValueError),  # not C-contiguous
        (0, np.zeros((4, 8))[:, ::2], ValueError),  # strided view
        (4, np.zeros((4, 8))[:, ::2], ValueError),
        (0, A_DEPTH.astype(np.float32), TypeError),  # wrong dtype
        (0, A_DEPTH.astype(np.int64), TypeError),
        (0, A_DEPTH.astype(np.complex128), TypeError),
        (0, A_DEPTH.astype(">f8"), TypeError),  # byte-swapped
        (0, A_DEPTH.tolist(), TypeError),  # no buffer protocol
        (3, 1.0, TypeError),
        (4, None, TypeError),
        (0, np.full((4, 4), np.nan), ValueError),  # non-finite
        (4, np.full((4, 4), np.inf), ValueError),
    ],
)
def test_c_kernel_rejects_bad_buffers(index: int, value: object, exc: type) -> None:
    args = _good_args()
    args[index] = value
    with pytest.raises(exc):
        _care.nk_solve(*args, 8, 1e-12)


@needs_c
def test_c_kernel_rejects_read_only_outputs_and_bad_options() -> None:
    args = _good_args()
    args[4].setflags(write=False)
    with pytest.raises(ValueError, match="writable"):
        _care.nk_solve(*args, 8, 1e-12)
    args = _good_args()
    with pytest.raises(ValueError):
        _care.nk_solve(*args, 0, 1e-12)
    with pytest.raises(ValueError):
        _care.nk_solve(*args, 8, -1.0)
    with pytest.raises(ValueError):
        _care.nk_solve(*args, 8, 1e-12, np.zeros((4, 1)))  # K must be (m, n)
    with pytest.raises(TypeError):
        _care.nk_solve(*args, "8", 1e-12)
    with pytest.raises(TypeError):
        _care.nk_solve(*args[:4])
    ro_k = np.zeros((1, 4))
    ro_k.setflags(write=False)
    with pytest.raises(ValueError):
        _care.nk_solve(*args, 8, 1e-12, ro_k)


@needs_c
def test_c_kernel_fuzz_never_crashes() -> None:
    rng = np.random.default_rng(3)
    for _ in range(300):
        n = int(rng.integers(1, 10))
        m = int(rng.integers(1, 4))
        shapes = [(n, n), (n, m), (n, n), (m, m), (n, n)]
        args = []
        for shape in shapes:
            if rng.random() < 0.15:
                shape = (shape[0] + int(rng.integers(-1, 2)), shape[1])
            x = rng.standard_normal(shape) * 10.0 ** rng.integers(-3, 4)
            args.append(np.ascontiguousarray(x))
        try:
            status, iterations, residual = _care.nk_solve(*args, int(rng.integers(1, 10)), 1e-12)
        except (ValueError, TypeError):
            continue
        assert status in (0, 1, 2, 3)
        assert 1 <= iterations
        assert isinstance(residual, float)


@needs_c
def test_c_kernel_aliasing_is_harmless() -> None:
    """P may alias an input: inputs are copied before P is written."""
    q = np.ascontiguousarray(solve_care_scipy(A_DEPTH, B_DEPTH, Q_DEPTH, R_DEPTH))
    p = q  # same object used as Q and as the in/out P
    before = p.copy()
    st, _, _ = _care.nk_solve(A_DEPTH, B_DEPTH, q, np.ones((1, 1)), p, 8, 1e-12)
    # the warm start (the LQR solution for Q_DEPTH) stabilises A, so Newton-Kleinman must converge
    assert st == 0
    np.testing.assert_allclose(p, solve_care_scipy(A_DEPTH, B_DEPTH, before, R_DEPTH), rtol=1e-8)
