"""Snakemake script: the target population of one speed ranked by chi_z over [T_int, T],
T_int from the ordinary guided run of the strategy (config/studies/tint_selection.yaml)."""

from turbnav.core.progress import tee_output

with tee_output(snakemake.log[0]):
    from turbnav.io.results import open_dataset, write_dataset_atomic
    from turbnav.study.selection_studies import tint_population

    ds = tint_population(
        [open_dataset(p) for p in snakemake.input.runs],
        open_dataset(snakemake.input.guided),
        snakemake.params.n_target,
        snakemake.params.statistic,
    )
    write_dataset_atomic(ds, snakemake.output[0])
    print(
        f"[tint_targets] {snakemake.wildcards.flow} vs{snakemake.wildcards.vs} "
        f"{snakemake.wildcards.variant} {snakemake.wildcards.strategy}: T_int = {ds.attrs['T_int_tau_eta']:.3f} tau_eta "
        f"({ds.attrs['T_int_T_E']:.3f} T_E), threshold over [T_int, T] = "
        f"{ds.attrs['threshold_chi_z']:.4f}",
        flush=True,
    )
