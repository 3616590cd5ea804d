"""Snakemake script (rule random_pool_targets): the target population of one speed from its
ordinary pool plus its random-direction runs, by the paper's rule
(turbnav.study.targets.build_target_population)."""

from turbnav.core.progress import tee_output

with tee_output(snakemake.log[0]):
    import turbnav.swim.random_direction  # noqa: F401  (registers random_dir: its runs' name)
    from turbnav.io.results import open_dataset, write_dataset_atomic
    from turbnav.study.random_pool import RANDOM_STRATEGY, label_sources
    from turbnav.study.targets import build_target_population
    from turbnav.swim.registry import STRATEGY_CODES, local_strategy

    runs = [open_dataset(p) for p in [*snakemake.input.pool, *snakemake.input.random]]
    ds = build_target_population(runs, snakemake.params.n_target)
    label_sources(ds, {**STRATEGY_CODES, RANDOM_STRATEGY: local_strategy(RANDOM_STRATEGY).code})
    write_dataset_atomic(ds, snakemake.output[0])
    n_rand = int((ds.source_strategy.values == local_strategy(RANDOM_STRATEGY).code).sum())
    print(
        f"[random_pool] v_s={ds.attrs['v_s_u_rms']}: {ds.sizes['target']} of "
        f"{ds.attrs['n_pool']}, {n_rand} random-direction, threshold chi_z = "
        f"{ds.attrs['threshold_chi_z']:.4f}",
        flush=True,
    )
