# PAM force fit f(pressure, contraction), eq. (1); written by airgait characterize from pam_characterization.csv.
pam_fit:
  degree_pressure: 2
  degree_contraction: 3
  terms:
  - '1'
  - x
  - y
  - x^2
  - x*y
  - y^2
  - x^2*y
  - x*y^2
  - y^3
  coefficients:
  - 0.31868571629722875
  - 0.003165892762649441
  - 55.75960990984397
  - 1.046300366300075e-11
  - -0.01312406825492193
  - -530.6760467859788
  - 5.882590137138356e-11
  - 0.008167975892239625
  - 1380.0024704641119
  pressure_range_pa:
  - 0.0
  - 600000.0
  contraction_range:
  - 0.0
  - 0.275
  rmse_n: 4.597970464632575
  source: airgait characterize config/pam_characterization.csv (virtual bench, simulated hip_flexor, Tondu-Lopez r0 10 mm, alpha0 23 deg, k 1.25, noise 5 N, seed 20240604)
