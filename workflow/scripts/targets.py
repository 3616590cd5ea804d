"""Snakemake script: the target population at one v_s from all its baseline runs."""

from turbnav.progress import tee_output

with tee_output(snakemake.log[0]):
    from turbnav.analysis import build_target_population
    from turbnav.store import clean_stale_outputs, open_dataset, write_dataset_atomic

    clean_stale_outputs(snakemake.output)

    ds = build_target_population(
        [open_dataset(p) for p in snakemake.input.runs], snakemake.params.n_target
    )
    write_dataset_atomic(ds, snakemake.output[0])
    print(
        f"[targets] v_s={ds.attrs['v_s_u_rms']}: {ds.sizes['target']} of {ds.attrs['n_pool']}, "
        f"threshold chi_z = {ds.attrs['threshold_chi_z']:.4f}",
        flush=True,
    )
