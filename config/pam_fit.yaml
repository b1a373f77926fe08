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
  - -0.5466953199361833
  - 0.0031930930463438026
  - -21.00506405041286
  - -4.201431290018846e-11
  - -0.013194878403088129
  - 197.09169392320769
  - 3.068927012646122e-10
  - 0.00797803245704526
  - -315.7161460035982
  pressure_range_pa:
  - 0.0
  - 600000.0
  contraction_range:
  - 0.0
  - 0.28
  rmse_n: 4.303542909199567
  source: 'PROVISIONAL: Tondu-Lopez law, replaced by the bench fit'
