"""Snakemake script (rule density_targets): one population of the denser-populations study
at one speed, top<N> (the N best of the ordinary pool) or frac<N> (the N best of a pool
grown by initial-position replicates at the paper's selected fraction),
turbnav.study.density.density_population."""

from turbnav.core.progress import tee_output

with tee_output(snakemake.log[0]):
    from turbnav.io.results import open_dataset, write_dataset_atomic
    from turbnav.study.density import density_population, parse_population

    design, n_target = parse_population(snakemake.wildcards.population)
    runs = [open_dataset(p) for p in snakemake.input.runs]
    k = int(snakemake.params.n_runs)  # pool runs per replicate, replicate after replicate
    by_replicate = [runs[i : i + k] for i in range(0, len(runs), k)]
    ds = density_population(design, n_target, by_replicate, int(snakemake.params.n_reference))
    write_dataset_atomic(ds, snakemake.output[0])
    print(
        f"[density] {snakemake.wildcards.population} v_s={ds.attrs['v_s_u_rms']:.4g}: "
        f"{ds.sizes['target']} of {ds.attrs['n_pool']} ({len(by_replicate)} replicate(s)), "
        f"threshold chi_z = {ds.attrs['threshold_chi_z']:.4f}, "
        f"mean chi_z = {float(ds.chi_z.mean()):.4f}",
        flush=True,
    )
