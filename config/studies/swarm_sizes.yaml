# Study: larger swarms (issue 24, item 4; the paper's Discussion: "swarms with more swimmers
# could provide denser target populations"). Swarms of N = 1e3, 3e3 and 1e4 swimmers in the
# same box at v_s = 4 u_rms, each against the baseline of its own size and initial positions
# (p_target 1), over 3 initial-position replicates. Merged over config/config.yaml:
#   snakemake --cores 2 --configfile config/studies/swarm_sizes.yaml
# Table results/studies/swarm_sizes/dns64/table.csv, figure results/figures/swarm_sizes.pdf;
# results in docs/results.md, "Larger swarms".

swarm_size_study:
  v_s: [4 u_rms]
  p_target: [0.5, 0.9]
  T_p_T_E: 1.0
  n_swimmers: [1000, 3000, 10000]
  replicates: 3
