# Time-domain indicators and Fisher feature selection (docs/features.md).
# Keep the top k channel x indicator candidates of the Fisher ranking fitted on the training split.
k: 3
# pairwise = paper Eq. 48 summed over class pairs i<j; fisher_score = between/within scatter.
criterion: pairwise
# Scaling of the selected features, fitted on the training split and stored in every checkpoint
# (gearnet.features.standardize.FeatureScaler; docs/evaluation.md gives the evidence for the default;
# untuned models testing beyond the training range, e.g. train_low_test_high, do better with robust):
# standard (z-score) | robust (median / IQR) | quantile (empirical CDF, then z) | log (log of the
# amplitude indicators std, rms, sr, s_alpha, then z).
scaling: quantile
# Explicit list overriding k, e.g. [rms, crest_factor, sr] or ["a1:rms"]; null = use k.
names: null
# Channels whose indicators are candidates (names from the store); null = all.
channels: null
# Indicator variants (gearnet.features.IndicatorSettings).
variants:
  entropy: energy        # energy | histogram | wentropy
  entropy_bins: 64       # histogram entropy only
  std_ddof: 1            # 1 (MATLAB std) or 0
  bias_corrected: false  # skewness/kurtosis sample-size correction (scipy bias=False)
  kurtosis_excess: false # false: Gaussian kurtosis = 3
  eop: kurtosis          # kurtosis (of the TKEO) | mean (mean TKEO)
  peak: abs              # abs: max|x| | max: max x (crest, clearance, impulse factors)
# Segments with NaN/inf: raise (error naming store, segment, channel) | drop (log the count).
on_invalid: raise
# Keep computed split features in memory (keyed on store file, variants and indices).
cache: true
# Segments per vectorised chunk; eager (plain torch) or compiled (torch.compile, faster on big CPU runs).
batch_size: 256
backend: eager
