"""The local learning environments (turbnav.rl): the built-in flow's card against grid
averages, the return against chi_z, the surfing policy against the workflow's surf runs,
the in-kernel linear policy against Python stepping, seeding, autoreset, check_env."""

import math

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")

import turbnav.rl  # noqa: E402,F401  (registers the ids)
from turbnav.flows.analytic import random_modes, sample_on_grid  # noqa: E402
from turbnav.flows.fields import GridFlow, ModeFlow  # noqa: E402
from turbnav.flows.store import FlowStoreWriter  # noqa: E402
from turbnav.flows.storeflow import StoreFlow  # noqa: E402
from turbnav.rl.batch import LocalBatch, evaluate_linear_policy  # noqa: E402
from turbnav.rl.default_flow import mode_flow_card  # noqa: E402
from turbnav.rl.features import OBS_DIM, SURF  # noqa: E402
from turbnav.rl.local_env import LocalEnv, LocalVectorEnv, surf_action  # noqa: E402
from turbnav.swim.headings import SURF as SURF_CODE  # noqa: E402
from turbnav.swim.headings import headings  # noqa: E402
from turbnav.swim.runs import RunSpec, run_ensemble  # noqa: E402
from turbnav.swim.runsetup import initial_positions, run_seed, run_window  # noqa: E402
from turbnav.core.units import Units  # noqa: E402

L = 2 * np.pi
MODES = random_modes(12, 3, seed=5, amplitude=1.0, omega=2.0)
CARD = dict(u_rms=1.0, eta=0.05, tau_eta=0.1, u_eta=0.5, T_E=0.5, T_L=1.0, box_size=L)


@pytest.fixture(scope="module")
def grid_flow():
    """A gridded flow with frames every 0.1: the episodes below cross several windows."""
    times = np.arange(14) * 0.1
    return GridFlow(sample_on_grid(MODES, 16, times, L), times, 0.1, L)


@pytest.fixture(scope="module")
def store_flow(tmp_path_factory):
    times = 0.5 + np.arange(14) * 0.1
    frames = sample_on_grid(MODES, 16, times, L)
    path = tmp_path_factory.mktemp("rl") / "store.zarr"
    with FlowStoreWriter(path, n=16, box_size=L, viscosity=0.01, source="test", provenance={}) as w:
        for i, t in enumerate(times):
            w.write_frame(i, float(t), frames[i])
    return StoreFlow(path)


def test_mode_flow_card_against_grid_averages():
    """u_rms, tau_eta = <A:A>^-1/2 and T_E from averages over a grid that resolves every
    product of two modes exactly (|n| <= 3: 16 points per side), not from the mode table."""
    card = mode_flow_card(MODES, L)
    n = 16
    g = np.arange(n) * (L / n)
    x, y, z = (a.ravel() for a in np.meshgrid(g, g, g, indexing="ij"))
    flow = ModeFlow(MODES, L)
    u0, A = flow.evaluate(np.zeros_like(x), x, y, z)
    assert math.sqrt(np.mean(np.sum(u0**2, axis=0))) == pytest.approx(card["u_rms"], rel=1e-12)
    aa = np.mean(np.sum(A**2, axis=(0, 1)))
    assert card["tau_eta"] == pytest.approx(aa**-0.5, rel=1e-12)
    # T_E: the autocorrelation at fixed points, integrated to its first zero
    ds = card["T_E"] / 200
    r_prev, total, s = 1.0, 0.0, 0.0
    norm = np.mean(np.sum(u0 * u0, axis=0))
    while True:
        s += ds
        u1, _ = flow.evaluate(np.full_like(x, s), x, y, z, want_grad=False)
        r = np.mean(np.sum(u0 * u1, axis=0)) / norm
        if r <= 0:
            total += 0.5 * r_prev * ds * r_prev / (r_prev - r)
            break
        total += 0.5 * (r_prev + r) * ds
        r_prev = r
    assert card["T_E"] == pytest.approx(total, rel=2e-4)


def test_return_is_chi_z_and_threads_do_not_matter():
    flow = ModeFlow(MODES, L)
    out = []
    for threads in (1, 2):
        b = LocalBatch(flow, CARD, n_swimmers=7, v_s=0.5, duration_tau_eta=6.0, threads=threads)
        b.reset(seed=3)
        rng = np.random.default_rng(0)
        ret = np.zeros(7)
        done = False
        while not done:
            _, r, done = b.step(rng.standard_normal((7, 3)))
            ret += r
        chi = b.chi_z()
        # chi_z by Eq. 5 from the path, written out
        z0 = initial_positions(7, L, np.random.default_rng(3))[2]
        T = b.n_steps * 0.05 * CARD["tau_eta"]
        np.testing.assert_array_equal(chi, (b.pos[2] - z0 - 0.5 * T) / (1.0 * T))
        np.testing.assert_allclose(ret, chi, rtol=0, atol=1e-13)
        out.append((b.pos.copy(), ret))
    np.testing.assert_array_equal(out[0][0], out[1][0])
    np.testing.assert_array_equal(out[0][1], out[1][1])


def _surf_run_and_env(flow, card, n=12, tau=0.5, v_s=0.7, sampling="every_step"):
    spec = RunSpec(
        "surf",
        v_s,
        param=tau,
        n_swimmers=n,
        seed=9,
        dt_ctrl_tau_eta=0.5,
        substeps=3,
        duration_tau_eta=9.0,
        sampling=sampling,
    )
    ds = run_ensemble(flow, card, spec, progress=False)
    pos0 = initial_positions(n, flow.box_size, run_seed(spec.seed, spec.seed_key()))
    t0, _ = run_window(flow, spec, Units.from_card(card))
    env = LocalVectorEnv(
        n,
        flow,
        card,
        v_s=v_s,
        dt_ctrl_tau_eta=0.5,
        substeps=3,
        duration_tau_eta=9.0,
        tau_surf_tau_eta=tau,
        sampling=sampling,
    )
    obs, _ = env.reset(seed=0, options={"t_start": t0, "positions": pos0})
    ret = np.zeros(n)
    while True:
        obs, r, term, trunc, info = env.step(surf_action(obs))
        ret += r
        assert not term.any()
        if trunc.all():
            break
    return ds, info["chi_z"], ret, env


@pytest.mark.parametrize("kind", ["modes", "grid", "store", "grid-paper"])
def test_surf_policy_reproduces_the_surf_run(kind, grid_flow, store_flow):
    """The environment's dynamics are the workflow's: a policy returning the observation's
    surfing heading gives the surf run's chi_z bit for bit (same integrator kernel, same flow
    windows, the surfing heading passed through unchanged), and its return is that chi_z to
    the round-off of a sum of 18 rewards."""
    flows = {"modes": ModeFlow(MODES, L), "grid": grid_flow, "store": store_flow}
    flow = flows[kind.split("-")[0]]
    sampling = "paper" if kind.endswith("paper") else "every_step"
    ds, chi, ret, env = _surf_run_and_env(flow, CARD, sampling=sampling)
    assert env.batch.n_steps == ds.sizes["time"] - 1 == 18
    if kind != "modes":
        assert env.batch._windows.chunk < env.batch.n_steps  # several windows crossed
    np.testing.assert_array_equal(chi, ds.chi_z.values)
    np.testing.assert_array_equal(env.batch.pos[2], ds.z.values[:, -1])
    np.testing.assert_allclose(ret, ds.chi_z.values, rtol=0, atol=1e-14)


def test_random_starts_on_a_store_stay_inside_it(store_flow):
    """Episodes drawn over a stored flow: start times spread over the times where an
    episode fits, every episode runs to its end (its last window inside the store)."""
    env = LocalVectorEnv(3, store_flow, CARD, duration_tau_eta=6.0)  # 0.6 of 1.3 time units
    starts = []
    obs, _ = env.reset(seed=5)
    for _ in range(4 * (env.batch.n_steps + 1)):
        if env.batch.k == 0:
            starts.append(env.batch.t_origin)
        obs, r, term, trunc, info = env.step(surf_action(obs))
    lo, hi = store_flow.t_range
    assert len(set(starts)) == 4
    assert all(lo <= t0 and t0 + env.batch.setup.T <= hi + 1e-12 for t0 in starts)


def test_features_are_the_headings_of_the_flow_sample():
    flow = ModeFlow(MODES, L)
    b = LocalBatch(flow, CARD, n_swimmers=5, duration_tau_eta=2.0, tau_surf_tau_eta=2.0)
    obs = b.reset(seed=1)
    u, A = flow.evaluate(np.full(5, b.t), *b.pos)
    np.testing.assert_allclose(obs[:, 0:3], u.T / CARD["u_rms"], rtol=1e-15)
    np.testing.assert_allclose(obs[:, 3:12], A.reshape(9, 5).T * CARD["tau_eta"], rtol=1e-15)
    surf = headings(SURF_CODE, 2.0 * CARD["tau_eta"], A)
    np.testing.assert_array_equal(obs[:, SURF], surf.T)
    cga = headings(1, math.radians(45.0), A)
    np.testing.assert_array_equal(obs[:, 15:18], cga.T)


def test_action_rule():
    """A unit vector passes unchanged, any other is normalised, zero swims up."""
    flow = ModeFlow(MODES, L)
    b = LocalBatch(flow, CARD, n_swimmers=4, v_s=1.0, duration_tau_eta=2.0)
    p = np.tile(np.array([[1.0], [2.0], [3.0]]), (1, 4))
    n = np.array([0.6, 0.0, 0.8])
    b.reset(positions=p, t_start=0.0)
    b.step(np.array([n, 7.0 * n, [0.0, 0.0, 0.0], [0.0, 0.0, 1.0]]))
    np.testing.assert_allclose(b.hd[:, 1], n, rtol=0, atol=2e-16)
    np.testing.assert_array_equal(b.hd[:, 0], n)
    np.testing.assert_array_equal(b.hd[:, 2], [0.0, 0.0, 1.0])
    np.testing.assert_array_equal(b.pos[:, 2], b.pos[:, 3])
    with pytest.raises(ValueError, match="finite"):
        b.step(np.full((4, 3), np.nan))


def test_linear_policy_in_the_kernel_equals_python_stepping():
    flow = ModeFlow(MODES, L)
    rng = np.random.default_rng(7)
    W = rng.standard_normal((2, 3, OBS_DIM))
    b = rng.standard_normal((2, 3))
    b[:, 2] += 2.0
    cfg = dict(v_s=0.8, duration_tau_eta=5.0, substeps=2)
    chi = evaluate_linear_policy(W, b, flow, CARD, n_swimmers=6, seed=4, **cfg)
    assert chi.shape == (2, 6)
    for p in range(2):
        # the same kernel heading, stepped from Python: bit for bit
        batch = LocalBatch(flow, CARD, n_swimmers=6, **cfg)
        batch.reset(seed=4)
        done = False
        while not done:
            _, _, done = batch.step(batch.linear_headings(W[p], b[p]))
        np.testing.assert_array_equal(batch.chi_z(), chi[p])
        # the policy written in NumPy: equal to the round-off of the matrix product
        batch.reset(seed=4)
        obs, done = batch.obs, False
        while not done:
            a = obs @ W[p].T + b[p]
            obs, _, done = batch.step(a / np.linalg.norm(a, axis=1, keepdims=True))
        np.testing.assert_allclose(batch.chi_z(), chi[p], rtol=0, atol=1e-9)
        np.testing.assert_array_equal(
            evaluate_linear_policy(W[p], b[p], flow, CARD, n_swimmers=6, seed=4, **cfg), chi[p]
        )


def test_vector_env_seeding_and_autoreset():
    flow = ModeFlow(MODES, L)

    def rollout(seed):
        env = LocalVectorEnv(4, flow, CARD, duration_tau_eta=0.15)  # 3 control intervals
        obs, _ = env.reset(seed=seed)
        frames = [obs]
        rng = np.random.default_rng(1)
        flags = []
        for _ in range(8):
            obs, r, term, trunc, info = env.step(rng.standard_normal((4, 3)))
            frames.append(obs)
            flags.append((r.copy(), trunc.copy(), "chi_z" in info))
        return np.array(frames), flags, env

    a, fa, env = rollout(11)
    b, _, _ = rollout(11)
    c, _, _ = rollout(12)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a[0], c[0])
    trunc = [f[1].all() for f in fa]
    assert trunc == [False, False, True, False, False, False, True, False]
    # the step after truncation resets: zero rewards, a new start (position and time)
    assert np.all(fa[3][0] == 0.0) and not fa[3][1].any()
    assert not np.array_equal(a[4], a[0])
    assert fa[2][2] and not fa[1][2]
    assert env.observation_space.shape == (4, OBS_DIM)
    assert env.metadata["autoreset_mode"] == gym.vector.AutoresetMode.NEXT_STEP


def test_check_env_and_make():
    from gymnasium.utils.env_checker import check_env

    check_env(LocalEnv(ModeFlow(MODES, L), CARD, duration_tau_eta=1.0), skip_render_check=True)
    env = gym.make("turbnav/Local-v0")  # no arguments: the built-in flow
    obs, _ = env.reset(seed=0)
    assert obs.shape == (OBS_DIM,) and np.isfinite(obs).all()
    assert env.unwrapped.batch.setup.n_steps == 451  # 5 T_L of the built-in flow
    venv = gym.make_vec("turbnav/Local-v0", num_envs=3, flow=ModeFlow(MODES, L), card=CARD)
    assert isinstance(venv, LocalVectorEnv) and venv.num_envs == 3
    assert gym.make("turbnav.rl:turbnav/Local-v0").spec.id == "turbnav/Local-v0"


def test_rl_is_a_layer_nothing_else_imports():
    """turbnav.rl imports only core, io, flows, swim (and itself); no other package module
    (turbnav.api and the learning study's job module aside) and no workflow script imports
    it or gymnasium; the learning study's job imports only rl's Gym-free modules."""
    import ast
    from pathlib import Path

    root = Path(turbnav.rl.__file__).parents[2].parent
    pkg = root / "src" / "turbnav"

    def imports(path):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                yield node.module
            elif isinstance(node, ast.Import):
                yield from (a.name for a in node.names)

    allowed = ("turbnav.core", "turbnav.io", "turbnav.flows", "turbnav.swim", "turbnav.rl")
    for f in (pkg / "rl").glob("*.py"):
        for m in imports(f):
            if m.startswith("turbnav.") and m not in ("turbnav._numba",):
                assert m.startswith(allowed), f"{f.name} imports {m}"
    others = [p for p in pkg.rglob("*.py") if "rl" not in p.relative_to(pkg).parts[:1]]
    others += list((root / "workflow" / "scripts").glob("*.py"))
    for f in others:
        if f.name == "api.py" and f.parent == pkg:
            continue
        if f == pkg / "pipeline" / "learning_job.py":  # the learning study (issue 26)
            for m in imports(f):
                assert m in (
                    "turbnav.rl.train",
                    "turbnav.rl.policies",
                    "turbnav.rl.switching",
                ) or not (m.startswith("turbnav.rl") or m.startswith("gymnasium")), f"{f}: {m}"
            continue
        for m in imports(f):
            assert not (m.startswith("turbnav.rl") or m.startswith("gymnasium")), f"{f}: {m}"


def test_ids_register_only_where_their_module_exists(monkeypatch):
    """Guided-v0 and SwarmGuided-v0 stay unregistered until their modules exist; an id
    whose module exists is registered (once) without importing it."""
    import importlib.util

    from turbnav.rl import registration

    for env_id, (entry, _) in registration.ENVIRONMENTS.items():
        exists = importlib.util.find_spec(entry.split(":")[0]) is not None
        assert (env_id in turbnav.rl.REGISTERED) == exists, env_id
    assert "turbnav/Local-v0" in turbnav.rl.REGISTERED
    envs = {
        "turbnav/Probe-v0": ("turbnav.rl.default_flow:default_flow", None),
        "turbnav/Missing-v0": ("turbnav.rl.no_such_module:Env", None),
    }
    monkeypatch.setattr(registration, "ENVIRONMENTS", envs)
    try:
        assert registration.register_all() == ["turbnav/Probe-v0"]
        assert registration.register_all() == ["turbnav/Probe-v0"]
        assert "turbnav/Missing-v0" not in gym.registry
    finally:
        gym.registry.pop("turbnav/Probe-v0", None)
