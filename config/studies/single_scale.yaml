# Study: a single-scale flow (issue 25, item 5; the paper's first open question: "whether
# the advantage of trajectory guidance relies on multiscale turbulence or persists in
# single-scale flows"). Four realisations of a synthetic flow with all its energy on the
# shell round(|k|) = 2 (solenoidal Fourier modes with Ornstein-Uhlenbeck amplitudes,
# turbnav.flows.single_scale; flow source single_scale), matched to the default DNS flow
# dns64, run through the whole chain (local sweeps, targets, guided paper + rescaled, swarm)
# and compared with the DNS flows dns64, dns64-s2..s4 (config/ensemble.yaml's first four:
# their results must exist under results/, no rule here makes them). Merged over
# config/config.yaml:
#   snakemake --cores 2 --configfile config/studies/single_scale.yaml
# Table results/studies/single_scale/table.csv (+ ladder.csv, table.md), figure
# results/figures/studies/single_scale.{pdf,png}; results in docs/studies/single_scale.md.

flow:
  # the defaults every single_scale entry of flows: is merged over (the flow: block of
  # config/config.yaml, dns64, is not run: flows: replaces it)
  single_scale:
    n: 64                    # dns64's grid
    k0: 2.0                  # the DNS's energy-containing scale: its forced band |k| <= 2
    shell_half_width: 0.5    # |k| rounded to 2: |m|^2 in {3, 4, 5, 6}, 31 mode pairs
    u_rms: 1.0455            # dns64's card u_rms (3-D norm)
    tau_c: 2.337             # start of the calibration below
    T_E_target: 2.337        # dns64's card T_E (= 6.88 tau_eta): tau_c solved per
                             # realisation so that the card's T_E equals it
    nu: 0.012                # nominal viscosity (dns64's): eta, epsilon, u_eta, Re_lambda
    seed: 1
    dt_store: 0.051560410593060144   # dns64's frame interval
    duration: 11.085488277507931     # dns64's duration (216 frames)
    normalise: true          # the record's mean <|u|^2> is u_rms^2 exactly

flows:
  - {name: ss64, group: ss64, source: single_scale, single_scale: {seed: 1}}
  - {name: ss64-s2, group: ss64, source: single_scale, single_scale: {seed: 2}}
  - {name: ss64-s3, group: ss64, source: single_scale, single_scale: {seed: 3}}
  - {name: ss64-s4, group: ss64, source: single_scale, single_scale: {seed: 4}}

local:
  half_split: true

# CPU: one initial-position replicate per swarm configuration (default 3) and the Reynolds
# ladder's swarm grid (p_target 0.5, 0.9, 1; T_p = 1 T_E) at the default speeds 2, 4 u_rms
swarm:
  v_s: [2 u_rms, 4 u_rms]
  p_target: [0.5, 0.9, 1.0]
  T_p_T_E: [1.0]
  replicates: 1

single_scale_study:
  reference_flows: [dns64, dns64-s2, dns64-s3, dns64-s4]
  # the guided runs of the reference flows that exist: paper on all four, rescaled on dns64
  reference_guided:
    paper: [dns64, dns64-s2, dns64-s3, dns64-s4]
    rescaled: [dns64]
  reference_swarm_flows: [dns64]
  swarm_p_target: 0.5
  swarm_T_p_T_E: 1.0
  # docs/results.md, "Scaling fits and the extrapolation to Re_lambda 418": pred / best
  # local = A (u_eta/u_rms)^beta (column strength)^gamma over 12 flows, given here by its
  # extrapolated value at the paper's flow (u_rms/u_eta = 17.98, column strength 0.69)
  ladder:
    source: "docs/results.md, Scaling fits (12 flows, 95 % bootstrap intervals)"
    variant: paper
    u_rms_over_u_eta_ref: 17.98
    column_strength_ref: 0.69
    fits:
      - {v_s: 0.89 u_rms, ratio_ref: 2.09, ratio_ref_lo95: 1.67, ratio_ref_hi95: 2.86, beta: -0.43, gamma: -0.22}
      - {v_s: 2 u_rms, ratio_ref: 1.75, ratio_ref_lo95: 1.44, ratio_ref_hi95: 2.24, beta: -0.30, gamma: -0.27}
      - {v_s: 4 u_rms, ratio_ref: 1.95, ratio_ref_lo95: 1.53, ratio_ref_hi95: 2.59, beta: -0.42, gamma: -0.02}
