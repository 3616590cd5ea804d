# Offline end-to-end run of the JHTDB point-query path: merged over config/smoke.yaml and
# config/paper.yaml; answers come from the fake client (an analytic flow), never from JHTDB.
flow:
  name: jhtdbfake
  jhtdb:
    fake_client: true
    max_points: 16
swimmers:
  n_swimmers: 8
  dt_ctrl_tau_eta: 0.1
  substeps: 5
  duration_tau_eta: 2.0
local:
  v_s: [0.5 u_rms, 2 u_rms]
  theta_c_deg: [30, 60]
  tau_surf_tau_eta: [0.5, 2.0]
  distributions_at: [0.5 u_rms, 2 u_rms]
targets:
  n_target: 10
