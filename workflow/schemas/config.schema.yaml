$schema: "https://json-schema.org/draft/2020-12/schema"
title: turbnav workflow configuration
description: Units are the paper's (u_rms, eta, tau_eta, T_E) unless a key says otherwise.
type: object
required: [flow, swimmers, local, targets]
additionalProperties: false
$defs:
  speed:
    type: string
    pattern: "^\\s*\\+?([0-9]+(\\.[0-9]*)?|\\.[0-9]+)([eE][+-]?[0-9]+)?\\s*(u_rms|u_eta)\\s*$"
    description: "a speed with its unit: '0.89 u_rms' (3-D rms velocity) or '1 u_eta' (Kolmogorov velocity); a bare number is refused"
  speeds: {type: array, uniqueItems: true, items: {$ref: "#/$defs/speed"}}
  flow:
    type: object
    required: [name, source]
    additionalProperties: false
    properties:
      name: {type: string, pattern: "^[A-Za-z0-9_.-]+$", description: "folder name under results/flow"}
      source: {enum: [dns, store, jhtdb, single_scale], description: "where the flow comes from (single_scale: the synthetic one-shell flow of turbnav.flows.single_scale)"}
      single_scale:
        type: object
        required: [n, k0, u_rms, tau_c, nu, seed, dt_store, duration]
        additionalProperties: false
        description: "synthetic single-scale flow (source single_scale): solenoidal Fourier modes on one shell with Ornstein-Uhlenbeck amplitudes (turbnav.flows.single_scale); simulation units of the 2 pi box"
        properties:
          n: {type: integer, minimum: 8, maximum: 1024, multipleOf: 2, description: "grid points per side (even)"}
          k0: {type: number, exclusiveMinimum: 0, description: "shell centre |m| (integer wavevectors of the 2 pi box)"}
          shell_half_width: {type: number, exclusiveMinimum: 0, description: "the shell k0 - w <= |m| < k0 + w (default 0.5: |m| rounded to k0)"}
          u_rms: {type: number, exclusiveMinimum: 0, description: "target <|u|^2>^(1/2), 3-D norm, simulation units"}
          tau_c: {type: number, exclusiveMinimum: 0, description: "OU correlation time of the amplitudes, simulation time units (with T_E_target: the start of the calibration)"}
          T_E_target: {type: ["number", "null"], exclusiveMinimum: 0, description: "if set, tau_c is solved per realisation so that the card's T_E equals this (simulation time units; default null: tau_c as given)"}
          nu: {type: number, exclusiveMinimum: 0, description: "nominal viscosity: only the card's Kolmogorov scales (eta, epsilon, u_eta, Re_lambda) use it"}
          seed: {type: integer, minimum: 0}
          dt_store: {type: number, exclusiveMinimum: 0, description: "frame interval, simulation time units"}
          duration: {type: number, exclusiveMinimum: 0, description: "recorded duration, simulation time units (round(duration/dt_store) + 1 frames)"}
          normalise: {type: boolean, description: "rescale the record so its time-mean <|u|^2> is u_rms^2 exactly (default true)"}
      dns:
        type: object
        required: [n, nu, power, k_force, cfl, seed, dt_store_tau_eta, duration_T_L]
        additionalProperties: false
        properties:
          n: {type: integer, minimum: 8, maximum: 1024, multipleOf: 2, description: "grid points per side (even)"}
          nu: {type: number, exclusiveMinimum: 0, description: "kinematic viscosity, simulation units"}
          power: {type: number, exclusiveMinimum: 0, description: "energy injection rate"}
          k_force: {type: number, exclusiveMinimum: 0, maximum: 4, description: "forcing band 0 < |k| <= k_force"}
          k_force_min: {type: number, minimum: 0, maximum: 4, description: "lower edge of the forcing band k_force_min <= |k| <= k_force (default 0)"}
          cfl: {type: number, exclusiveMinimum: 0, maximum: 1.5}
          seed: {type: integer, minimum: 0}
          dt_store_tau_eta: {type: number, exclusiveMinimum: 0, maximum: 5, description: "frame interval in tau_eta"}
          duration_T_L: {type: number, exclusiveMinimum: 0, description: "recorded duration in T_L"}
      store:
        type: object
        additionalProperties: false
        properties:
          path: {type: ["string", "null"]}
      jhtdb:
        type: object
        additionalProperties: false
        description: "JHTDB flow source (turbnav.jhtdb); token from the environment variable token_env"
        properties:
          dataset: {type: string, description: "JHTDB dataset title, e.g. isotropic1024coarse"}
          mode: {enum: [points, cutout], description: "point queries (JHTDBFlow) or a cutout into the flow store"}
          token_env: {type: string, pattern: "^[A-Za-z_][A-Za-z0-9_]*$", description: "name of the environment variable holding the token (never the token itself)"}
          velocity_method: {enum: [none, lag4, lag6, lag8, m1q4, m2q8]}
          gradient_method: {enum: [m1q4, m2q8, fd4noint, fd6noint, fd8noint, fd4lag4]}
          time_method: {enum: [pchip, linear], description: "pchip on the server, or two 'none' queries combined linearly"}
          max_points: {type: integer, minimum: 1, maximum: 2000000, description: "points per request (4096 with the public testing token)"}
          requests_in_flight: {type: integer, minimum: 1, maximum: 16, description: "requests of one control time sent at once (velocity and gradient, batches, both frames of time_method linear); answers and cache order as with 1"}
          cache_dir: {type: ["string", "null"]}
          rates_points_per_s: {type: array, minItems: 1, items: {type: number, exclusiveMinimum: 0}}
          lockstep: {enum: [speed, all], description: "runs advanced together in one job: all runs of one speed, or all runs"}
          fake_client: {type: boolean, description: "tests only: answers from an analytic flow, never from JHTDB"}
          service_url: {type: ["string", "null"], description: "base address of the service (null: the client's own, https://web.idies.jhu.edu); e.g. the local emulator's"}
          metadata_url: {type: ["string", "null"], description: "the client's dataset metadata JSON (null: the client's default)"}
          request_timeout_s: {type: ["number", "null"], exclusiveMinimum: 0, description: "HTTP timeout of one request (null: the client's 1000 s)"}
          max_requests_per_s: {type: ["number", "null"], exclusiveMinimum: 0, description: "client-side pacing: data requests started per second at most (null: no pacing), to meet a known rate limit without 429 answers"}
          T_E_measure:
            type: object
            additionalProperties: false
            description: "T_E (not published) measured by the card job from u at lattice^3 fixed points every frame_stride-th stored frame, unless constants.T_E is given; lattice 0: not measured"
            properties:
              lattice: {type: integer, minimum: 0}
              frame_stride: {type: integer, minimum: 1}
          retry:
            type: object
            additionalProperties: false
            properties:
              max_attempts: {type: integer, minimum: 1}
              base_delay_s: {type: number, minimum: 0}
              max_delay_s: {type: number, minimum: 0}
              jitter: {type: number, minimum: 0, maximum: 1}
              min_split_points: {type: integer, minimum: 1}
              rate_limit_wait_s: {type: number, minimum: 0, description: "total seconds one request may wait on rate-limit answers (429, or 503 with Retry-After: honoured, not counted as failed attempts, never split) before the job stops"}
          constants:
            type: object
            additionalProperties: false
            properties:
              nu: {type: number, exclusiveMinimum: 0}
              u_prime: {type: number, exclusiveMinimum: 0, description: "rms of one velocity component"}
              epsilon: {type: number, exclusiveMinimum: 0}
              eta: {type: number, exclusiveMinimum: 0}
              tau_eta: {type: number, exclusiveMinimum: 0}
              taylor_lambda: {type: number, exclusiveMinimum: 0}
              Re_lambda: {type: number, exclusiveMinimum: 0}
              integral_length: {type: number, exclusiveMinimum: 0}
              T_L: {type: number, exclusiveMinimum: 0}
              T_E: {type: ["number", "null"], exclusiveMinimum: 0}
              grid_n: {type: integer, minimum: 4}
              box_size: {type: number, exclusiveMinimum: 0}
              dt_frame: {type: number, exclusiveMinimum: 0}
              t_start: {type: number}
              t_end: {type: number}
              time_steps: {type: integer, minimum: 2}
              k_max: {type: number, exclusiveMinimum: 0}
          cutout:
            type: ["object", "null"]
            additionalProperties: false
            properties:
              x: {type: array, minItems: 2, maxItems: 2, items: {type: integer, minimum: 1}, description: "[first, last] grid index, 1-based inclusive"}
              y: {type: array, minItems: 2, maxItems: 2, items: {type: integer, minimum: 1}}
              z: {type: array, minItems: 2, maxItems: 2, items: {type: integer, minimum: 1}}
              t: {type: array, minItems: 2, maxItems: 2, items: {type: integer, minimum: 1}, description: "[first, last] time index, 1-based inclusive"}
              stride: {type: integer, minimum: 1}
              t_stride: {type: integer, minimum: 1}
              max_points_per_request: {type: integer, minimum: 1}
      checks:
        type: object
        additionalProperties: false
        default: {}
        description: "checks of the flow before any swimmer runs (first job after the flow)"
        properties:
          min_duration_T_L: {type: number, exclusiveMinimum: 0, default: 1.0, description: "shortest accepted flow, in T_L (measured on the flow card)"}
          min_k_max_eta: {type: number, minimum: 0, default: 1.0, description: "smallest accepted k_max eta"}
          override:
            type: array
            uniqueItems: true
            default: []
            description: "checks to waive; recorded in the flow card and shown in figure titles"
            items: {enum: [short_flow, under_resolved, spinup_not_converged]}
properties:
  plugins:
    type: array
    uniqueItems: true
    default: []
    items: {type: string, pattern: "^[A-Za-z_][A-Za-z0-9_]*(\\.[A-Za-z_][A-Za-z0-9_]*)*$"}
    description: "Python modules that register local strategies of their own (turbnav.swim.registry; docs/plugins.md), imported before the config is validated; each must be importable (on PYTHONPATH or in the working directory) and its strategies' grids local.<sweep_key> given; their source files are part of the code digests of every stage that reads the strategies"
  flow:
    $ref: "#/$defs/flow"
    description: "the flow (or, with flows:, the defaults every entry of flows is merged over)"
  flows:
    type: array
    minItems: 1
    description: "an ensemble: each entry merged over flow: (name required; dns etc. only what differs)"
    items:
      type: object
      required: [name]
      additionalProperties: false
      properties:
        name: {type: string, pattern: "^[A-Za-z0-9_.-]+$", description: "folder name under results/flow"}
        group: {type: string, pattern: "^[A-Za-z0-9_.-]+$", description: "ensemble group whose statistics are pooled (default: ensemble)"}
        source: {enum: [dns, store, single_scale], description: "where the flow comes from"}
        dns: {type: object}
        single_scale: {type: object}
        store: {type: object}
        checks: {type: object}
  swimmers:
    type: object
    required: [n_swimmers, seed, dt_ctrl_tau_eta, substeps, sampling]
    additionalProperties: false
    properties:
      n_swimmers: {type: integer, minimum: 1}
      seed: {type: integer, minimum: 0}
      dt_ctrl_tau_eta: {type: number, exclusiveMinimum: 0, maximum: 1}
      substeps: {type: integer, minimum: 1, maximum: 1000}
      sampling: {enum: [every_step, paper]}
      duration_tau_eta: {type: ["number", "null"], exclusiveMinimum: 0, default: null, description: "swimmer run length (null: the whole stored flow)"}
  local:
    type: object
    required: [v_s, theta_c_deg, tau_surf_tau_eta]
    additionalProperties: false
    description: "local strategies (turbnav.swim.registry): one grid local.<sweep_key> per strategy with a parameter (a plug-in adds its own key)"
    properties:
      v_s: {$ref: "#/$defs/speeds", minItems: 1, description: "speeds with units, e.g. ['0.89 u_rms', '1 u_eta']"}
      half_split: {type: ["boolean", "null"], default: null, description: "also report the optimum chosen on one half of the swimmers and measured on the other (null: on for an ensemble of several flows)"}
      keep_runs: {type: boolean, default: true, description: "keep every local run's trajectory dataset (true), or delete it once every table, target population and figure that reads it is written (false: Snakemake temp outputs; ~1-2 GB per flow saved, but adding a speed or strategy later reruns that flow's local runs)"}
      theta_c_deg: {type: array, minItems: 1, uniqueItems: true, items: {type: number, minimum: 0, maximum: 90}, description: "grid of theta_c (degrees) of clamped gradient ascent (cga)"}
      tau_surf_tau_eta: {type: array, minItems: 1, uniqueItems: true, items: {type: number, minimum: 0}, description: "grid of tau_surf (tau_eta) of surfing (surf)"}
      distributions_at: {$ref: "#/$defs/speeds", default: [], description: "Fig. 1c, d speeds (in local.v_s)"}
  targets:
    type: object
    required: [n_target]
    additionalProperties: false
    properties:
      n_target: {type: integer, minimum: 1}
  threads:
    type: object
    additionalProperties: false
    default: {}
    properties:
      flow: {type: integer, minimum: 1, maximum: 256, default: 2, description: "threads of the flow job"}
      swimmers: {type: integer, minimum: 1, maximum: 256, default: 1, description: "threads per swimmer job"}
  execution:
    type: object
    additionalProperties: false
    default: {}
    properties:
      swimmer_jobs: {enum: [in_process, script], default: in_process, description: "how swimmer jobs (local, guided, swarm runs) and the per-speed tables between them (speed_optimum, targets) run: in_process = in threads of the Snakemake process (needs --force-use-threads, set in profiles/default; no per-job conda environment), script = a fresh Python process per job (use with --sdm conda and cluster executors)"}
  guided:
    type: object
    description: "target-guided navigation (paper Sec. III); lengths in eta, L (integral length) or L_box, times in tau_eta, T_E or T_L"
    required: [strategies, variants]
    additionalProperties: false
    properties:
      v_s: {type: ["array", "null"], items: {$ref: "#/$defs/speed"}, uniqueItems: true, default: null, description: "speeds with units (a subset of local.v_s; null: all of them)"}
      flows: {type: ["array", "null"], items: {type: string}, uniqueItems: true, default: null, description: "flows that run guided navigation (null: all)"}
      strategies: {type: array, uniqueItems: true, items: {enum: [greedy, pred]}}
      replicates: {type: integer, minimum: 1, default: 1, description: "independent initial-position seeds of every guided run (variant, speed, strategy); replicate 0 is the run of a config without replicates (results/guided/<flow>/<variant>/vs<v_s>/<strategy>.zarr), replicate r >= 1 is <strategy>-r<r>.zarr; the summary gives the mean over replicates with its SE"}
      variants:
        type: object
        minProperties: 1
        propertyNames: {pattern: "^[A-Za-z0-9_-]+$"}
        additionalProperties:
          type: object
          additionalProperties: false
          properties:
            r_track_eta: {type: number, minimum: 0}
            r_track_L: {type: number, minimum: 0}
            r_track_L_box: {type: number, minimum: 0}
            image_dz_eta: {type: number, minimum: 0}
            image_dz_L: {type: number, minimum: 0}
            image_dz_L_box: {type: number, minimum: 0}
            aim_margin_eta: {type: number, minimum: 0}
            aim_margin_L: {type: number, minimum: 0}
            aim_margin_L_box: {type: number, minimum: 0}
            smoothing_tau_eta: {type: number, exclusiveMinimum: 0}
            smoothing_T_E: {type: number, exclusiveMinimum: 0}
            smoothing_T_L: {type: number, exclusiveMinimum: 0}
            n_candidates: {type: integer, minimum: 1}
            heading: {enum: [reaim, held], description: "re-aim tracking headings every integration step, or hold them over dt_ctrl"}
            hysteresis_margin_u_rms: {type: number, minimum: 0, description: "swarm remedy (docs/readings.md, Swarm remedies): a target keeps its role while its score is at least the election cut less this margin (u_rms; absent or 0: off)"}
            hysteresis_keep_ratio: {type: number, minimum: 1, description: "swarm remedy: a target keeps its role while its score is at least that of rank round(ratio x n_target) (absent or 1: off; with a margin too, the lower of the two cuts)"}
            tracking_aim: {enum: [target, above, baseline], description: "swarm remedy: aim of a tracking swimmer: the target (absent: the paper), the point aim_margin above it, or the baseline heading while the target is below"}
            election: {enum: [ubar, gradient, trend], description: "swarm remedy: the election score, smoothed u_z (absent: the paper), or u_z predicted over election_horizon_* from the sampled gradient or from the smoothed u_z's trend"}
            election_horizon_tau_eta: {type: number, exclusiveMinimum: 0, description: "horizon of the predicted election score (with election gradient or trend)"}
            election_horizon_T_E: {type: number, exclusiveMinimum: 0}
            election_horizon_T_L: {type: number, exclusiveMinimum: 0}
            declump_eta: {type: number, minimum: 0, description: "swarm remedy: pursuers within this distance of a pursuer of lower index form a clump; the c-th of a clump takes its c-th best candidate (0 or absent: off)"}
            declump_L: {type: number, minimum: 0}
            declump_L_box: {type: number, minimum: 0}
            intercept_margin_u_rms: {type: number, minimum: 0, description: "swarm remedy: intercept only when J beats J_stay by this velocity (u_rms) times the horizon of J_stay (absent or 0: off)"}
            track_if_better: {type: boolean, description: "swarm remedy: track a target within r_track only if its predicted displacement over the horizon of J_stay (vbar_z T_p) beats J_stay, else rank the candidates as beyond r_track (absent or false: off)"}
      figures:
        type: object
        additionalProperties: false
        default: {}
        properties:
          variant: {type: ["string", "null"], default: null, description: "the variant drawn in Figs. 3 and 4 (null: the first of guided.variants)"}
          vz_at: {$ref: "#/$defs/speeds", default: [], description: "Fig. 3c, d speeds"}
          p_chi_at: {$ref: "#/$defs/speed", description: "Fig. 3b speed"}
          stats_at: {$ref: "#/$defs/speed", description: "Fig. 4 speed"}
  swarm:
    type: object
    description: "swarm navigation (paper Sec. IV)"
    required: [v_s, p_target, T_p_T_E]
    additionalProperties: false
    properties:
      v_s: {$ref: "#/$defs/speeds", description: "speeds with units (each must be in local.v_s: the baseline comes from there)"}
      flows: {type: ["array", "null"], items: {type: string}, uniqueItems: true, default: null, description: "flows that run swarms (null: all)"}
      p_target: {type: array, minItems: 1, uniqueItems: true, items: {type: number, exclusiveMinimum: 0, maximum: 1}, description: "fractions of targets"}
      T_p_T_E: {type: array, minItems: 1, uniqueItems: true, items: {type: number, exclusiveMinimum: 0}, description: "horizons in units of T_E"}
      variant: {type: string, default: paper, description: "the guided variant whose parameters (radii, smoothing, candidates, heading) the pursuers use"}
      j_stay: {enum: [horizon, remaining], default: horizon, description: "J_stay over the horizon T_p, or over the remaining time T - t (Eq. 9 as written)"}
      n_swimmers: {type: ["integer", "null", "array"], minimum: 2, items: {type: integer, minimum: 2}, minItems: 1, uniqueItems: true, default: null, description: "swarm size (null: swimmers.n_swimmers), or a list of sizes: the first is the size of Fig. 5 and the headline and of the run paths of old, each other size N runs every configuration too, at p<p>-Tp<T>-N<N>.zarr"}
      replicates: {type: integer, minimum: 1, default: 1, description: "independent initial-position seeds of every swarm configuration (variant, size, v_s, p_target, T_p); replicate 0 is the run of a config without replicates (p<p>-Tp<T>.zarr), replicate r >= 1 is p<p>-Tp<T>-r<r>.zarr; the summary, Fig. 5 and the headline give the mean over replicates with its SE"}
      variants:
        type: object
        default: {}
        propertyNames: {pattern: "^[A-Za-z0-9_-]+$"}
        additionalProperties: {type: object, properties: {base: {type: string}}}
        description: "swarm-only variants (no guided run): name -> guided-variant keys over those of base (a guided variant; default swarm.variant), e.g. {hyst: {hysteresis_keep_ratio: 1.5}}; merged, each must be a valid guided variant; name them in compare_variants"
      compare_variants: {type: array, uniqueItems: true, items: {type: string}, default: [], description: "further variants (names in guided.variants or swarm.variants) whose pursuers run every swarm configuration too, each at results/swarm/<flow>/<variant>-<j_stay>/; the summary of swarm.variant has a row per variant (column variant); Fig. 5 and the headline draw swarm.variant only"}
      fig5b:
        type: object
        required: [v_s, p_target, T_p_T_E]
        additionalProperties: false
        properties:
          v_s: {$ref: "#/$defs/speed"}
          p_target: {type: number, exclusiveMinimum: 0, maximum: 1}
          T_p_T_E: {type: number, exclusiveMinimum: 0}
  reynolds:
    type: object
    additionalProperties: false
    description: "Reynolds-number figure and scaling fits over every flow of an ensemble (results/figures/reynolds.*, results/reynolds/fits.*)"
    properties:
      speed: {$ref: "#/$defs/speed", default: "0.89 u_rms", description: "speed of panel (c) (in local.v_s)"}
      swarm_speed: {type: ["string", "null"], pattern: "^\\s*\\+?([0-9]+(\\.[0-9]*)?|\\.[0-9]+)([eE][+-]?[0-9]+)?\\s*(u_rms|u_eta)\\s*$", default: null, description: "speed of the swarm/guidance fit (in swarm.v_s; null: no such fit)"}
      n_boot: {type: integer, minimum: 100, default: 2000, description: "bootstrap resamples over flows"}
      groups:
        type: ["array", "null"]
        minItems: 1
        uniqueItems: true
        items: {type: string}
        default: null
        description: "groups (flows[].group) entering the figure and the fits (null: every group); lets the fit run on the groups that have finished while the others still compute"
  tuning:
    type: ["object", "null"]
    default: null
    description: "Optuna tuning of the swarm's guided parameters on training flows, checked on held-out flows (config/studies/swarm_tuning.yaml; rule tuning; needs the extra [tune])"
    required: [name, v_s, train_flows, test_flows, space]
    additionalProperties: false
    properties:
      name: {type: string, pattern: "^[A-Za-z0-9_.-]+$", description: "results/tuning/<name>/"}
      v_s: {$ref: "#/$defs/speeds", description: "speeds tuned, each its own study (each in local.v_s: the baseline comes from there)"}
      variant: {type: string, default: paper, description: "the guided variant the trials start from (its values are trial 0 where they lie in the space)"}
      run:
        type: object
        additionalProperties: false
        default: {}
        description: "the swarm run of every trial, unless a key is tuned"
        properties:
          p_target: {type: number, exclusiveMinimum: 0, maximum: 1, default: 0.5}
          T_p_T_E: {type: number, exclusiveMinimum: 0, default: 1.0}
          j_stay: {enum: [horizon, remaining], default: horizon}
      train_flows: {type: array, minItems: 1, uniqueItems: true, items: {type: string}, description: "flows (names in flows:) of the objective"}
      test_flows: {type: array, minItems: 1, uniqueItems: true, items: {type: string}, description: "held-out flows (names in flows:), never seen by the tuning"}
      n_trials: {type: integer, minimum: 1, default: 40, description: "finished trials per speed (a resumed study runs the missing ones)"}
      sampler: {enum: [tpe, cmaes, random], default: tpe}
      seed: {type: integer, default: 0, description: "sampler seed"}
      n_swimmers: {type: ["integer", "null"], minimum: 2, default: null, description: "swarm size (null: swimmers.n_swimmers)"}
      holdout_replicates: {type: integer, minimum: 1, default: 3, description: "initial-position replicates per flow in the held-out check"}
      space:
        type: object
        minProperties: 1
        description: "tuned keys: a guided-variant key (r_track_eta, aim_margin_eta, smoothing_tau_eta, n_candidates, remedy keys) or a run key (p_target, T_p_T_E, j_stay), each {low, high, log?, int?} or {choices: [...]}"
        additionalProperties:
          type: object
          additionalProperties: false
          properties:
            low: {type: number}
            high: {type: number}
            log: {type: boolean}
            int: {type: boolean}
            choices: {type: array, minItems: 1}
  swarm_size_study:
    type: ["object", "null"]
    default: null
    description: "swarms of several sizes in the same box, paired with the baseline of their size (config/studies/swarm_sizes.yaml; table results/studies/swarm_sizes/<flow>/table.csv, figure results/figures/swarm_sizes.*)"
    required: [v_s, p_target, n_swimmers]
    additionalProperties: false
    properties:
      v_s: {$ref: "#/$defs/speeds", description: "speeds (each in local.v_s)"}
      p_target: {type: array, minItems: 1, uniqueItems: true, items: {type: number, exclusiveMinimum: 0, maximum: 1}, description: "fractions of targets (1.0, the baseline from the same positions, is always run)"}
      T_p_T_E: {type: number, exclusiveMinimum: 0, default: 1.0, description: "horizon in T_E"}
      n_swimmers: {type: array, minItems: 1, uniqueItems: true, items: {type: integer, minimum: 2}, description: "swarm sizes"}
      replicates: {type: integer, minimum: 1, default: 3, description: "initial-position replicates per configuration"}
  tint_selection_study:
    type: ["object", "null"]
    default: null
    description: "targets ranked by chi_z over [T_int, T], T_int the median time to first tracking of the ordinary guided run (issue 25 item 1; config/studies/tint_selection.yaml; table results/studies/tint_selection/table.csv, figure results/figures/studies/tint_selection.*)"
    additionalProperties: false
    properties:
      v_s: {oneOf: [{type: "null"}, {$ref: "#/$defs/speeds"}], default: null, description: "speeds (each in guided.v_s); null: every guided speed"}
      variant: {type: string, default: paper, description: "guided variant (a key of guided.variants)"}
      strategies: {type: array, minItems: 1, uniqueItems: true, items: {enum: [greedy, pred]}, default: [greedy, pred], description: "guided strategies, each with its own T_int"}
      statistic: {enum: [median, mean], default: median, description: "T_int: this statistic of the time to first tracking over the swimmers that track"}
  segments_study:
    type: ["object", "null"]
    default: null
    description: "target populations of trajectory segments ranked over windows of T/n_segments, switched at the boundaries (issue 25 item 2; config/studies/segments.yaml; table results/studies/segments/table.csv, figure results/figures/studies/segments.*)"
    additionalProperties: false
    properties:
      n_segments: {type: array, minItems: 1, uniqueItems: true, items: {type: integer, minimum: 2}, default: [8, 4, 2], description: "segments per run (T_seg = T/n); n = 1 is the ordinary guided run, always the reference"}
      v_s: {oneOf: [{type: "null"}, {$ref: "#/$defs/speeds"}], default: null, description: "speeds (each in guided.v_s); null: every guided speed"}
      variant: {type: string, default: paper, description: "guided variant (a key of guided.variants)"}
      strategies: {type: array, minItems: 1, uniqueItems: true, items: {enum: [greedy, pred]}, default: [greedy, pred], description: "guided strategies"}
  random_pool_study:
    type: ["object", "null"]
    default: null
    description: "random-direction runs join the target pool of each speed (issue 25 item 3; config/studies/random_pool.yaml; tables results/studies/random_pool/*.csv, figure results/figures/studies/random_pool.*)"
    additionalProperties: false
    properties:
      v_s: {oneOf: [{type: "null"}, {$ref: "#/$defs/speeds"}], default: null, description: "speeds (each in local.v_s); null: every local speed"}
      n_random_runs: {type: integer, minimum: 1, default: 1, description: "random-direction runs per speed (swimmers.n_swimmers each; run r >= 1 from the seed key of replicate r)"}
      variant: {type: string, default: paper, description: "guided variant (a key of guided.variants) of the paired guided runs"}
      strategies: {type: array, minItems: 1, uniqueItems: true, items: {enum: [greedy, pred]}, default: [greedy, pred], description: "guided strategies run against both populations"}
  single_scale_study:
    type: ["object", "null"]
    default: null
    description: "the single-scale flow against the DNS (issue 25 item 5; config/studies/single_scale.yaml; table results/studies/single_scale/table.csv, figure results/figures/studies/single_scale.*)"
    required: [reference_flows]
    additionalProperties: false
    properties:
      reference_flows: {type: array, minItems: 1, uniqueItems: true, items: {type: string, pattern: "^[A-Za-z0-9_.-]+$"}, description: "DNS flows (not in flows:) whose existing results under results/ are compared: card, local summary and optimum, guided summary"}
      reference_guided: {type: object, default: {}, additionalProperties: {type: array, uniqueItems: true, items: {type: string}}, description: "guided variant -> those of reference_flows whose guided runs of it exist (results/guided/<flow>/<variant>/...)"}
      reference_swarm_flows: {type: array, uniqueItems: true, items: {type: string}, default: [], description: "those of reference_flows with a swarm summary of swarm.variant"}
      reference_kind: {type: string, default: dns, description: "label of the reference flows in the table"}
      kind: {type: string, default: single_scale, description: "label of the flows of flows: in the table"}
      swarm_p_target: {type: number, exclusiveMinimum: 0, maximum: 1, default: 0.5, description: "the swarm at this p_target (and swarm_T_p_T_E) over predictive guidance, beside the best swarm with p_target < 1"}
      swarm_T_p_T_E: {type: number, exclusiveMinimum: 0, default: 1.0}
      ladder:
        type: object
        additionalProperties: false
        description: "the Reynolds ladder's fit of pred / best local = A (u_eta/u_rms)^beta (column strength)^gamma (docs/results.md), as its value at a reference flow: ratio(x, c) = ratio_ref (x_ref/x)^beta (c/c_ref)^gamma with x = u_rms/u_eta"
        properties:
          source: {type: string}
          variant: {type: string, default: paper}
          u_rms_over_u_eta_ref: {type: number, exclusiveMinimum: 0}
          column_strength_ref: {type: number, exclusiveMinimum: 0}
          fits:
            type: array
            items:
              type: object
              required: [v_s, ratio_ref, beta, gamma]
              additionalProperties: false
              properties:
                v_s: {$ref: "#/$defs/speed"}
                ratio_ref: {type: number, exclusiveMinimum: 0}
                ratio_ref_lo95: {type: number}
                ratio_ref_hi95: {type: number}
                beta: {type: number}
                gamma: {type: number}
  learning_study:
    type: ["object", "null"]
    default: null
    description: "learned navigation policies trained on training flows and compared on held-out flows with their baseline from the same swimmers (issue 26; config/studies/learning.yaml; needs the extra [rl]; tables results/studies/learning/{table,flows}.csv, figure results/figures/studies/learning.*)"
    required: [train_flows, test_flows, policies]
    additionalProperties: false
    properties:
      seed: {type: integer, minimum: 0, default: 1, description: "seed of every training and evaluation stream"}
      train_flows: {type: array, minItems: 1, uniqueItems: true, items: {type: string}, description: "flows (names in flows:) the policies are trained on and their baseline chosen on"}
      test_flows: {type: array, minItems: 1, uniqueItems: true, items: {type: string}, description: "held-out flows (names in flows:), never seen by the training"}
      policies:
        type: object
        minProperties: 1
        description: "policy kinds by name (results/studies/learning/<name>/): each trained at each of its speeds"
        propertyNames: {pattern: "^[A-Za-z0-9_]+$"}
        additionalProperties:
          type: object
          required: [kind, v_s, budget]
          additionalProperties: false
          properties:
            kind: {enum: [local_linear, guided_switch], description: "local_linear: CMA-ES over a linear heading of the local observation (turbnav.rl.train), against the better of surf and CGA; guided_switch: CMA-ES over when to intercept, abandon or switch targets (turbnav.rl.switching), against predictive guidance (pred) from the same swimmers and targets"}
            variant: {type: string, default: paper, description: "guided_switch: the guided variant of the swimmers (a key of guided.variants; the pred it is compared with runs the same)"}
            v_s: {$ref: "#/$defs/speeds", description: "speeds, each trained on its own (each in local.v_s: the baseline comes from there)"}
            family: {enum: [symmetric, full], default: symmetric, description: "local_linear's policy family (turbnav.rl.policies): symmetric (10 coefficients respecting the symmetry about z) or full (W and b, 57); guided_switch has one family (11 coefficients, turbnav.rl.switching) and ignores the key"}
            eval_swimmers: {type: integer, minimum: 2, default: 1000, description: "swimmers per evaluation (the same for the policy and the baseline), over the whole stored flow"}
            budget:
              type: object
              required: [generations, n_swimmers]
              additionalProperties: false
              properties:
                generations: {type: integer, minimum: 1, description: "CMA-ES generations"}
                popsize: {type: ["integer", "null"], minimum: 2, default: null, description: "candidates per generation (null: CMA-ES's 4 + 3 ln dim)"}
                sigma0: {type: number, exclusiveMinimum: 0, default: 0.3, description: "initial step size (parameter units)"}
                n_swimmers: {type: integer, minimum: 2, description: "swimmers per candidate and training flow (new positions each generation)"}
                duration_tau_eta: {type: ["number", "null"], exclusiveMinimum: 0, default: null, description: "local_linear: training episode (null: the paper's, 5 T_L or the whole flow); guided_switch: must be null (an episode is the targets' whole span)"}
  density_study:
    type: ["object", "null"]
    default: null
    description: "denser target populations: N_target from the ordinary pool (design top) and from a pool grown by local-run replicates at the paper's selected fraction (design frac) (issue 25 item 4; config/studies/density.yaml; tables results/studies/density/{table,spread}.csv, figure results/figures/studies/density.*)"
    required: [v_s, n_target]
    additionalProperties: false
    properties:
      v_s: {$ref: "#/$defs/speeds", description: "speeds (each in local.v_s)"}
      frac_v_s: {oneOf: [{type: "null"}, {$ref: "#/$defs/speeds"}], default: null, description: "speeds of design frac (each in v_s; its pool needs N_target/targets.n_target replicates of every pool run); null: v_s"}
      n_target: {type: array, minItems: 1, uniqueItems: true, items: {type: integer, minimum: 1}, description: "population sizes; targets.n_target (the ordinary population, the paired reference) is always in the table"}
      designs: {type: array, minItems: 1, uniqueItems: true, items: {enum: [top, frac]}, default: [top, frac], description: "top: the N best of the ordinary pool; frac: the N best of a pool of N x (pool / targets.n_target) trajectories"}
      variant: {type: string, default: paper, description: "guided variant (a key of guided.variants)"}
      strategies: {type: array, minItems: 1, uniqueItems: true, items: {enum: [greedy, pred]}, default: [greedy, pred], description: "guided strategies run against every population"}
