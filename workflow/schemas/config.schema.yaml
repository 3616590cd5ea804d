$schema: "https://json-schema.org/draft/2020-12/schema"
title: turbnav workflow configuration
description: Units are the paper's (u_rms, eta, tau_eta, T_E) unless a key says otherwise.
type: object
required: [flow, swimmers, local, targets]
additionalProperties: false
properties:
  flow:
    type: object
    required: [name, source]
    additionalProperties: false
    properties:
      name: {type: string, pattern: "^[A-Za-z0-9_.-]+$", description: "folder name under results/flow"}
      source: {enum: [dns, store], description: "where the flow comes from"}
      dns:
        type: object
        additionalProperties: false
        properties:
          n: {type: integer, minimum: 8, maximum: 1024, multipleOf: 2, description: "grid points per side (even)"}
          nu: {type: number, exclusiveMinimum: 0, description: "kinematic viscosity, simulation units"}
          power: {type: number, exclusiveMinimum: 0, description: "energy injection rate"}
          k_force: {type: number, exclusiveMinimum: 0, maximum: 4, description: "forcing band 0 < |k| <= k_force"}
          cfl: {type: number, exclusiveMinimum: 0, maximum: 1.5}
          seed: {type: integer, minimum: 0}
          dt_store_tau_eta: {type: number, exclusiveMinimum: 0, maximum: 5, description: "frame interval in tau_eta"}
          duration_T_L: {type: number, exclusiveMinimum: 0, description: "recorded duration in T_L"}
      store:
        type: object
        additionalProperties: false
        properties:
          path: {type: ["string", "null"]}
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
      duration_tau_eta: {type: ["number", "null"], exclusiveMinimum: 0}
  local:
    type: object
    required: [v_s, theta_c_deg, tau_surf_tau_eta]
    additionalProperties: false
    properties:
      v_s: {type: array, minItems: 1, uniqueItems: true, items: {type: number, exclusiveMinimum: 0}}
      theta_c_deg: {type: array, minItems: 1, uniqueItems: true, items: {type: number, minimum: 0, maximum: 90}}
      tau_surf_tau_eta: {type: array, minItems: 1, uniqueItems: true, items: {type: number, minimum: 0}}
      distributions_at: {type: array, items: {type: number, exclusiveMinimum: 0}}
  targets:
    type: object
    required: [n_target]
    additionalProperties: false
    properties:
      n_target: {type: integer, minimum: 1}
  threads:
    type: object
    additionalProperties: false
    properties:
      flow: {type: integer, minimum: 1, maximum: 256, description: "threads of the flow job"}
      swimmers: {type: integer, minimum: 1, maximum: 256, description: "threads per swimmer job"}
  guided:
    type: object
    description: "target-guided navigation (paper Sec. III); lengths in eta, L (integral length) or L_box, times in tau_eta, T_E or T_L"
    required: [strategies, variants]
    additionalProperties: false
    properties:
      v_s: {type: ["array", "null"], items: {type: number, exclusiveMinimum: 0}, uniqueItems: true, description: "speeds in u_rms (a subset of local.v_s; null: all of them)"}
      strategies: {type: array, uniqueItems: true, items: {enum: [greedy, pred]}}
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
      figures:
        type: object
        additionalProperties: false
        properties:
          variant: {type: string, description: "the variant drawn in Figs. 3 and 4"}
          vz_at: {type: array, items: {type: number, exclusiveMinimum: 0}, description: "Fig. 3c, d speeds"}
          p_chi_at: {type: number, exclusiveMinimum: 0, description: "Fig. 3b speed"}
          stats_at: {type: number, exclusiveMinimum: 0, description: "Fig. 4 speed"}
