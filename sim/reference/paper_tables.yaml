# The paper's tables as data (Bosso, Gugliotta, Somà: "Design and simulation of railway vehicles braking
# operation using a scaled roller-rig"). Rig (1:5) scale unless a key says otherwise. Rows the paper keeps
# back as independent validation are listed with `withheld: true` and no values: the model predicts them.
# Loaded and validated by rigctl.model.reference; printed beside the model by `rigctl paper`.
source: /work/shared/paper/bosso-gugliotta-soma-braking-roller-rig.md

table1:
  title: "Table 1: braking times calculated analytically and numerically"
  note: >-
    A different configuration: a single 0.1 kg m² inertia braked by the two calipers (pad μ 0.4, r_b
    0.0725 m), pad normal force ramped to 100 N in 1 s (5.8 Nm); no wheel–roller contact. The "rpm"
    column reads as deg/s; times from the start of the ramp; ta is the analytical ramp-then-constant result.
  inertia_kgm2: 0.1
  max_normal_force_n: 100.0
  ramp_s: 1.0
  columns: [omega0_deg_s, omega1_radps, t1_minus_ts_s, ts_s, ta_s]
  rows:
    - {label: v1, omega0_deg_s: 1800, omega1_radps: 2.42, t1_minus_ts_s: 0.04, ts_s: 1.04, ta_s: 1.04}
    - {label: v2, omega0_deg_s: 3000, omega1_radps: 23.36, t1_minus_ts_s: 0.40, ts_s: 1.40, ta_s: 1.40}
    - {label: v3, omega0_deg_s: 6000, omega1_radps: 75.72, t1_minus_ts_s: 1.31, ts_s: 2.30, ta_s: 2.31}
    - {label: v4, omega0_deg_s: 12000, omega1_radps: 180.44, t1_minus_ts_s: 3.11, ts_s: 4.12, ta_s: 4.11}

table2:
  title: "Table 2: comparison between different adhesion laws, N = 96 kg, V = 100 km/h"
  mass_kg: 96
  v0_kmh: 100
  mu0: 0.4
  columns: [law, torque_nm, force_ratio, t_stop_s, s_stop_m]
  rows:
    - {law: fingberg, torque_nm: 32.46, force_ratio: 0.984, t_stop_s: 4.85, s_stop_m: 43.44}
    - {law: periard, torque_nm: 35.61, force_ratio: 0.99, t_stop_s: 4.54, s_stop_m: 41.43}
    - {law: constant, torque_nm: 35.61, force_ratio: 1.00, t_stop_s: 4.54, s_stop_m: 41.43}
  text:
    optimum_creepage_pct: {periard: 0.27, fingberg: 0.19}
    full_sliding_mu: {periard: 0.345, fingberg: 0.134}
    sliding_case: {fingberg: {t_stop_s: 7.32, s_stop_m: 49.39}, periard: {t_stop_s: 4.61, s_stop_m: 41.4}}

table3:
  title: "Table 3: stop time and distance against brake torque, N = 96 kg (Fingberg law, μ0 0.4)"
  mass_kg: 96
  law: fingberg
  mu0: 0.4
  v0_kmh: [50, 100, 150]
  note: >-
    Rows whose stop distance grows with torque are the paper's darkened (sliding) fields. The 34.74 Nm row
    at 50 km/h reads 15.4 m in the table (15.25 m in Table 6). "-" cells are absent here.
  rows:
    - {torque_nm: 5.8, v50: [11.38, 42.3], v100: [21.43, 147.7], v150: [31.52, 316.3]}
    - {torque_nm: 11.6, v50: [6.28, 26.4], v100: [11.34, 84.5], v150: [16.38, 174.3]}
    - {torque_nm: 17.4, v50: [4.61, 21.0], v100: [7.98, 63.37], v150: [11.33, 126.9]}
    - {torque_nm: 23.2, v50: [3.77, 18.2], v100: [6.30, 52.7], v150: [8.815, 103.1]}
    - {torque_nm: 29.0, v50: [3.27, 16.5], v100: [5.29, 46.2], v150: [7.30, 88.7]}
    - {torque_nm: 30.74, v150: [6.96, 85.5]}
    - {torque_nm: 30.97, v150: [6.916, 85.1]}
    - {torque_nm: 31.03, v150: [6.906, 85.0]}
    - {torque_nm: 31.09, v150: [13.93, 150.5], slides: [v150]}
    - {torque_nm: 31.32, v50: [3.12, 15.9], v100: [4.98, 44.3]}
    - {torque_nm: 31.90, v100: [4.93, 43.9]}
    - {torque_nm: 32.25, v100: [4.88, 43.6]}
    - {torque_nm: 32.36, v100: [4.86, 43.5]}
    - {torque_nm: 32.46, v100: [4.85, 43.4]}
    - {torque_nm: 32.48, v50: [3.05, 15.7], v100: [7.02, 47.6], v150: [14.46, 157.7], slides: [v100, v150]}
    - {torque_nm: 33.64, v50: [2.99, 15.5], v100: [7.22, 47.9], slides: [v100]}
    - {torque_nm: 34.22, v50: [2.96, 15.34]}
    - {torque_nm: 34.45, v50: [2.95, 15.3]}
    - {torque_nm: 34.68, v50: [2.93, 15.26]}
    - {torque_nm: 34.74, v50: [2.93, 15.4]}
    - {torque_nm: 34.8, v50: [3.13, 15.3], v100: [7.27, 49.4], v150: [14.73, 161.3], slides: [v50, v100, v150]}

table4:
  title: "Table 4: optimal adhesion against initial speed, N = 96 kg (Fingberg, μ0 0.4)"
  mass_kg: 96
  law: fingberg
  mu0: 0.4
  columns: [v0_kmh, creepage_pct, creep_force_n, force_ratio]
  rows:
    - {v0_kmh: 50, creepage_pct: 0.255, creep_force_n: 181.97, force_ratio: 0.99}
    - {v0_kmh: 100, creepage_pct: 0.197, creep_force_n: 170.03, force_ratio: 0.984}
    - {v0_kmh: 150, creepage_pct: 0.17, creep_force_n: 162.53, force_ratio: 0.97}

table5:
  title: "Table 5: optimal adhesion condition at different μ0, N = 96 kg, V = 100 km/h (Fingberg)"
  mass_kg: 96
  law: fingberg
  v0_kmh: 100
  columns: [mu0, creepage_pct, creep_force_n, force_ratio]
  rows:
    - {mu0: 0.4, creepage_pct: 0.197, creep_force_n: 170.03, force_ratio: 0.984}
    - {mu0: 0.2, withheld: true}
    - {mu0: 0.14, withheld: true}

table6:
  title: "Table 6: effect of the axle load (Fingberg, μ0 0.4)"
  law: fingberg
  mu0: 0.4
  columns: [v0_mps, mass_kg, torque_nm, t_stop_s, s_stop_m, decel_mps2]
  rows:
    - {v0_mps: 6.21, mass_kg: 96, torque_nm: 34.74, t_stop_s: 2.93, s_stop_m: 15.25, decel_mps2: 3.7}
    - {v0_mps: 6.21, mass_kg: 128, withheld: true}
    - {v0_mps: 6.21, mass_kg: 180, withheld: true}
    - {v0_mps: 12.42, mass_kg: 96, torque_nm: 32.47, t_stop_s: 4.84, s_stop_m: 43.44, decel_mps2: 3.46}
    - {v0_mps: 12.42, mass_kg: 128, withheld: true}
    - {v0_mps: 12.42, mass_kg: 180, withheld: true}
    - {v0_mps: 18.63, mass_kg: 96, torque_nm: 31.03, t_stop_s: 6.9, s_stop_m: 84.97, decel_mps2: 3.3}
    - {v0_mps: 18.63, mass_kg: 128, withheld: true}
    - {v0_mps: 18.63, mass_kg: 180, withheld: true}
